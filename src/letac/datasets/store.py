"""letac's own grasp data set format: a zarr (v3) store, one group per trial, written atomically.

Layout::

    DIR/zarr.json                  root group; attrs: format, format_version, metadata (the resolved
                                   collection config, code version, source), complete (false while
                                   a collection or import is still writing; stores without the
                                   key predate it and are complete), created by the writer
    DIR/trials/zarr.json           group holding the trials
    DIR/trials/<trial_id>/         one group per trial; attrs: trial_id, material, object_name,
                                   label_kind, p_slip_mm, load_r_mm, n_frames, digest,
                                   per_frame_columns, truth_columns, extra
        frames     (T, H, W, 3) uint8, chunk = 1 frame, all in one shard (one file), zstd
        per_frame  (T, 6) float64, columns ``PER_FRAME_COLUMNS``:
                   width_mm (gripper width when the frame was taken), velocity_mm_s (training
                   velocity input v, the paper's rule), label_mm (p_slip per frame; nan where a
                   pseudo-label is fitted on read), load_n (external load, nan if unknown),
                   time_s (capture time from the trial's start), in_contact (0/1)
        truth      (T, K) float64, columns ``truth_columns``: simulator ground truth per frame
                   (forces, slide, stick ratio, contact area, marker signal), when present
        reference  (1, H, W, 3) uint8, as ``frames``: the trial's sensor's no-contact frame (what
                   a difference-input model subtracts; :meth:`ZarrGraspDataset.reference_image`),
                   when the writer knew it (``letac collect`` records it; stores from before
                   that and imports without one lack it)
    DIR/.staging/                  trials being written (a run killed mid-trial leaves debris here)

A trial is written into ``.staging`` and then renamed into ``trials/`` (``os.rename`` is atomic on
one file system), so a reader sees a trial completely or not at all and a killed run loses at most
the trial in flight. Few arrays per trial on purpose: zarr 3 costs milliseconds per array and per
chunk file, so a trial is three data files (frames as one shard, two small tables) plus metadata.
Trials are never overwritten; a store is only replaced with ``force``. (No fsync: this guards
against killed processes, not against power loss.) A store is marked incomplete from its creation
(or a resume) until :meth:`DatasetWriter.finish`; readers refuse an incomplete store unless asked
for it (``open_dataset(..., allow_partial=True)``, as ``letac dataset info`` does, with a warning).

Labels: ``label_kind`` is "measured" (slip seen), "pseudo" (already fitted, e.g. imported),
"empty" (no-contact frames) or "no_slip" (pseudo-label fitted per material on read, from the
measured trials' p_slip against ``load_n``, or against ``load_r_mm`` where loads are unknown).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import uuid
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from letac.config import atomic_write_text, require, to_mapping
from letac.datasets.labels import fit_load_line
from letac.datasets.records import FrameRecord, LabelKind
from letac.errors import DataError, InputError
from letac.outputs import claim_output_dir

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "DatasetWriter",
    "StoreLabelOptions",
    "StoredLabelKind",
    "TrialData",
    "ZarrGraspDataset",
    "code_version",
    "is_letac_store",
    "partial_store_note",
    "read_store_metadata",
    "write_trial",
]

FORMAT_NAME = "letac.grasp-dataset"
FORMAT_VERSION = 1
StoredLabelKind = Literal["measured", "pseudo", "empty", "no_slip"]
_SAFE_ID = re.compile(r"^[A-Za-z0-9_.-]+$")
_VECTOR_FIELDS = ("width_mm", "velocity_mm_s", "label_mm", "load_n", "time_s")
PER_FRAME_COLUMNS: tuple[str, ...] = (*_VECTOR_FIELDS, "in_contact")
"""Columns of a trial's ``per_frame`` table (T, 6) float64; ``in_contact`` is stored as 0/1."""


def code_version() -> str:
    """letac's version plus git commit (``letac.version.code_version``), for dataset metadata."""
    from letac.version import code_version as _code_version

    return _code_version()


def _trial_key(trial_id: str) -> str:
    key = trial_id.replace("/", "__")
    if not _SAFE_ID.match(key) or key.startswith("."):
        raise InputError(f"trial id {trial_id!r}: use letters, digits, '_', '-', '.', '/' only")
    return key


@dataclass(frozen=True, eq=False)
class TrialData:
    """One trial in memory, ready to write (T frames).

    ``label_mm`` is nan for every frame of a ``no_slip`` trial. ``truth`` holds per-frame
    simulator ground truth (each (T,) float); ``extra`` JSON-ready trial metadata (leader
    offsets, seeds, slip onset ...). ``reference`` is the no-contact frame (H, W, 3) uint8 of the
    trial's sensor, None where unknown.
    """

    trial_id: str
    material: str
    object_name: str
    label_kind: StoredLabelKind
    frames: NDArray[np.uint8]
    width_mm: NDArray[np.float64]
    velocity_mm_s: NDArray[np.float64]
    label_mm: NDArray[np.float64]
    load_n: NDArray[np.float64]
    in_contact: NDArray[np.bool_]
    time_s: NDArray[np.float64]
    load_r_mm: float = float("nan")
    p_slip_mm: float = float("nan")
    truth: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    extra: Mapping[str, Any] = field(default_factory=dict)
    reference: NDArray[np.uint8] | None = None

    def __post_init__(self) -> None:
        _trial_key(self.trial_id)
        f = self.frames
        if f.dtype != np.uint8 or f.ndim != 4 or f.shape[-1] != 3 or f.shape[0] == 0:
            raise InputError(
                f"trial {self.trial_id}: frames must be (T>0, H, W, 3) uint8, got {f.dtype} {f.shape}"
            )
        r = self.reference
        if r is not None and (r.dtype != np.uint8 or r.shape != f.shape[1:]):
            raise InputError(
                f"trial {self.trial_id}: reference must be one uint8 frame {f.shape[1:]}, "
                f"got {r.dtype} {r.shape}"
            )
        n = f.shape[0]
        for name in (*_VECTOR_FIELDS, "in_contact"):
            if np.shape(getattr(self, name)) != (n,):
                raise InputError(f"trial {self.trial_id}: {name} must have shape ({n},)")
        for name, arr in self.truth.items():
            if np.shape(arr) != (n,) or not _SAFE_ID.match(name):
                raise InputError(
                    f"trial {self.trial_id}: truth {name!r} must be named [A-Za-z0-9_.-] and shape ({n},)"
                )

    @property
    def n_frames(self) -> int:
        """T, the number of frames."""
        return int(self.frames.shape[0])

    def digest(self) -> str:
        """sha256 of every array and label field: equal digests, equal trials."""
        h = hashlib.sha256()
        head = {
            "trial_id": self.trial_id,
            "material": self.material,
            "object_name": self.object_name,
            "label_kind": self.label_kind,
            "load_r_mm": repr(float(self.load_r_mm)),
            "p_slip_mm": repr(float(self.p_slip_mm)),
            "extra": to_mapping(dict(self.extra)),
        }
        h.update(json.dumps(head, sort_keys=True).encode())
        h.update(np.ascontiguousarray(self.frames).data)
        for name in (*_VECTOR_FIELDS, "in_contact"):
            h.update(name.encode())
            h.update(np.ascontiguousarray(getattr(self, name)).data)
        for name in sorted(self.truth):
            h.update(name.encode())
            h.update(np.ascontiguousarray(self.truth[name], dtype=np.float64).data)
        if self.reference is not None:  # absent: the digest of a trial written before references
            h.update(b"reference")
            h.update(np.ascontiguousarray(self.reference).data)
        return h.hexdigest()


def is_letac_store(root: str | os.PathLike[str]) -> bool:
    """True when ``root`` is a letac zarr store (root ``zarr.json`` with our format tag)."""
    meta = Path(root) / "zarr.json"
    if not meta.is_file():
        return False
    try:
        attrs = json.loads(meta.read_text()).get("attributes", {})
    except (OSError, ValueError):
        return False
    return bool(attrs.get("format") == FORMAT_NAME)


def _root_attrs(root: Path) -> dict[str, Any]:
    attrs: dict[str, Any] = json.loads((root / "zarr.json").read_text()).get("attributes", {})
    return attrs


def _set_complete(root: Path, complete: bool) -> None:
    """Mark the store's root group complete or not (atomic rewrite of its ``zarr.json``)."""
    meta = json.loads((root / "zarr.json").read_text())
    meta.setdefault("attributes", {})["complete"] = complete
    atomic_write_text(root / "zarr.json", json.dumps(meta, indent=2))


def partial_store_note(root: str | os.PathLike[str]) -> str | None:
    """None for a complete store; else one line saying it is partial and how to finish it."""
    p = Path(root)
    attrs = _root_attrs(p)
    if attrs.get("complete", True) is not False:
        return None
    n = len(_list_trials(p))
    source = attrs.get("metadata", {}).get("source")
    fix = (
        "rerun the same `letac dataset import-letac` command to finish it"
        if source == "authors-import"
        else "rerun the same `letac collect` command with --resume to finish it"
    )
    return f"{p} is a partial store ({n} trials; the command writing it stopped early); {fix}"


def read_store_metadata(root: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``metadata`` attribute (resolved config, code version, source) of a store."""
    meta = Path(root) / "zarr.json"
    attrs = json.loads(meta.read_text()).get("attributes", {})
    version = attrs.get("format_version")
    if version != FORMAT_VERSION:
        raise DataError(
            f"{root}: dataset format version {version}, this letac reads {FORMAT_VERSION}; convert it"
        )
    out: dict[str, Any] = attrs.get("metadata", {})
    return out


def write_trial(root: str | os.PathLike[str], trial: TrialData) -> str:
    """Write ``trial`` into the store at ``root`` atomically; returns its digest.

    Safe to call from many processes at once (each trial id from one writer only). Refuses to
    replace an existing trial.
    """
    base = Path(root)
    key = _trial_key(trial.trial_id)
    final = base / "trials" / key
    if final.exists():
        raise DataError(f"{final}: trial already written; a dataset is never overwritten in place")
    staging = base / ".staging" / f"{key}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
    staging.parent.mkdir(parents=True, exist_ok=True)
    digest = trial.digest()
    try:
        # The group is written without zarr's API: zarr 3 costs ~1.5 ms of CPU per frame in its
        # sharding pipeline and several ms per metadata file. The bytes are those zarr writes
        # (metadata and chunks compared with zarr's own in tests), so zarr reads the store.
        n, h, w, _ = trial.frames.shape
        staging.mkdir()
        _write_json(staging / "frames" / "zarr.json", frames_array_metadata(trial.frames.shape))
        _write_chunk(staging / "frames", 4, _frames_shard_bytes(trial.frames))
        table = np.stack([np.asarray(getattr(trial, c), dtype=np.float64) for c in PER_FRAME_COLUMNS], axis=1)
        _write_json(staging / "per_frame" / "zarr.json", table_array_metadata(table.shape))
        _write_chunk(staging / "per_frame", 2, table.astype("<f8").tobytes())
        truth_names = sorted(trial.truth)
        if truth_names:
            tt = np.stack([np.asarray(trial.truth[c], dtype=np.float64) for c in truth_names], axis=1)
            _write_json(staging / "truth" / "zarr.json", table_array_metadata(tt.shape))
            _write_chunk(staging / "truth", 2, tt.astype("<f8").tobytes())
        if trial.reference is not None:
            ref = trial.reference[None]
            _write_json(staging / "reference" / "zarr.json", frames_array_metadata(ref.shape))
            _write_chunk(staging / "reference", 4, _frames_shard_bytes(ref))
        attrs = {
            "trial_id": trial.trial_id,
            "material": trial.material,
            "object_name": trial.object_name,
            "label_kind": trial.label_kind,
            "p_slip_mm": _json_float(trial.p_slip_mm),
            "load_r_mm": _json_float(trial.load_r_mm),
            "n_frames": n,
            "image_shape": [h, w],
            "digest": digest,
            "per_frame_columns": list(PER_FRAME_COLUMNS),
            "truth_columns": truth_names,
            "extra": to_mapping(dict(trial.extra)),
        }
        _write_json(staging / "zarr.json", {"attributes": attrs, "zarr_format": 3, "node_type": "group"})
        try:
            os.rename(staging, final)
        except OSError:
            if final.exists():
                raise DataError(
                    f"{final}: another writer stored this trial first; run one collection per store"
                ) from None
            raise
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return digest


FRAME_ZSTD_LEVEL = 1


def _frames_shard_bytes(frames: NDArray[np.uint8]) -> bytes:
    """One zarr v3 shard holding every frame as its own zstd chunk, index at the end.

    Layout (zarr v3 ``sharding_indexed``): the inner chunks' compressed bytes in C order, then the
    index (T x [offset, nbytes] as little-endian uint64) and its crc32c (4 bytes, little-endian).
    """
    import google_crc32c
    from numcodecs import Zstd

    codec = Zstd(level=FRAME_ZSTD_LEVEL)
    blobs = [codec.encode(np.ascontiguousarray(f)) for f in frames]
    index = np.empty((len(blobs), 2), dtype="<u8")
    offset = 0
    for k, blob in enumerate(blobs):
        index[k] = (offset, len(blob))
        offset += len(blob)
    index_bytes = index.tobytes()
    return b"".join([*blobs, index_bytes, google_crc32c.value(index_bytes).to_bytes(4, "little")])


def _array_metadata(
    shape: tuple[int, ...],
    data_type: str,
    chunk_shape: tuple[int, ...],
    codecs: list[dict[str, Any]],
    fill_value: float | int,
) -> dict[str, Any]:
    return {
        "shape": list(shape),
        "data_type": data_type,
        "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": list(chunk_shape)}},
        "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
        "fill_value": fill_value,
        "codecs": codecs,
        "attributes": {},
        "zarr_format": 3,
        "node_type": "array",
        "storage_transformers": [],
    }


def frames_array_metadata(shape: tuple[int, ...]) -> dict[str, Any]:
    """zarr v3 metadata of a trial's frames: one shard, one zstd chunk per frame."""
    inner = {
        "chunk_shape": [1, *shape[1:]],
        "codecs": [
            {"name": "bytes"},
            {"name": "zstd", "configuration": {"level": FRAME_ZSTD_LEVEL, "checksum": False}},
        ],
        "index_codecs": [{"name": "bytes", "configuration": {"endian": "little"}}, {"name": "crc32c"}],
        "index_location": "end",
    }
    return _array_metadata(
        tuple(shape), "uint8", tuple(shape), [{"name": "sharding_indexed", "configuration": inner}], 0
    )


def table_array_metadata(shape: tuple[int, ...]) -> dict[str, Any]:
    """zarr v3 metadata of an uncompressed float64 table held in one chunk."""
    return _array_metadata(
        tuple(shape), "float64", tuple(shape), [{"name": "bytes", "configuration": {"endian": "little"}}], 0.0
    )


def _write_json(path: Path, obj: Mapping[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        text = json.dumps(obj, indent=2, allow_nan=False)
    except ValueError:
        raise InputError(f"{path}: metadata holds nan or inf; use None for missing numbers") from None
    path.write_text(text)


def _write_chunk(array_dir: Path, ndim: int, data: bytes) -> None:
    """Write the single chunk (key c/0/.../0) of an array whose grid has one chunk."""
    path = array_dir.joinpath("c", *(["0"] * ndim))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)


def _read_attrs(group_dir: Path) -> dict[str, Any]:
    """Attributes of a zarr v3 group (its zarr.json), without zarr's machinery."""
    meta = json.loads((group_dir / "zarr.json").read_text())
    if meta.get("node_type") != "group":
        raise DataError(f"{group_dir}: not a zarr group")
    attrs: dict[str, Any] = meta.get("attributes", {})
    return attrs


def _read_table(array_dir: Path) -> NDArray[np.float64]:
    """A float64 table: read directly when it has the layout letac writes, else through zarr."""
    meta = json.loads((array_dir / "zarr.json").read_text())
    shape = tuple(int(x) for x in meta.get("shape", ()))
    chunk = array_dir.joinpath("c", *(["0"] * len(shape)))
    if meta == table_array_metadata(shape) and chunk.is_file():
        data = np.frombuffer(chunk.read_bytes(), dtype="<f8")
        if data.size == int(np.prod(shape)):
            return data.reshape(shape).astype(np.float64)
    import zarr

    return np.asarray(zarr.open_array(str(array_dir), mode="r")[...], dtype=np.float64)


class _ShardFrames:
    """Random access to the frames of one trial stored as letac writes them (one zstd shard):
    a frame by its index, a run of frames by a slice, all by ``...``.

    Reads the shard index once (checking its crc32c) and then each frame's compressed bytes
    alone: ~10x faster than zarr's generic path for single frames.
    """

    def __init__(self, shard: Path, shape: tuple[int, ...]) -> None:
        import google_crc32c

        self.shard = shard
        self.shape = shape
        n = shape[0]
        nbytes_index = 16 * n + 4
        with shard.open("rb") as fh:
            fh.seek(-nbytes_index, os.SEEK_END)
            tail = fh.read(nbytes_index)
        index_bytes, crc = tail[:-4], tail[-4:]
        if google_crc32c.value(index_bytes).to_bytes(4, "little") != crc:
            raise DataError(f"{shard}: shard index checksum mismatch; the trial is damaged")
        self.index = np.frombuffer(index_bytes, dtype="<u8").reshape(n, 2)

    def __getitem__(self, k: Any) -> NDArray[np.uint8]:
        from numcodecs import Zstd

        if isinstance(k, int | np.integer):
            offset, length = (int(v) for v in self.index[int(k)])
            if offset == 2**64 - 1:  # chunk never written: the fill value
                return np.zeros(self.shape[1:], dtype=np.uint8)
            with self.shard.open("rb") as fh:
                fh.seek(offset)
                blob = fh.read(length)
            raw = Zstd().decode(blob)
            return np.frombuffer(raw, dtype=np.uint8).reshape(self.shape[1:])
        if k is Ellipsis:
            k = slice(None)
        if isinstance(k, slice):
            picked = range(*k.indices(self.shape[0]))
            if not picked:
                return np.empty((0, *self.shape[1:]), dtype=np.uint8)
            return np.stack([self[i] for i in picked])
        raise TypeError(f"frames index must be an int, a slice or ..., got {k!r}")


def _open_frames(array_dir: Path) -> Any:
    """Frames of a trial: the fast shard reader for letac's own layout, zarr for anything else."""
    meta = json.loads((array_dir / "zarr.json").read_text())
    shape = tuple(int(x) for x in meta.get("shape", ()))
    shard = array_dir.joinpath("c", *(["0"] * len(shape)))
    if len(shape) == 4 and meta == frames_array_metadata(shape) and shard.is_file():
        return _ShardFrames(shard, shape)
    import zarr

    return zarr.open_array(str(array_dir), mode="r")


def _stored_kind(value: Any, path: Path) -> StoredLabelKind:
    if value == "measured" or value == "pseudo" or value == "empty" or value == "no_slip":
        return value
    raise DataError(f"{path}: unknown label_kind {value!r}; the trial is damaged")


def _json_float(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def _float(x: Any) -> float:
    return float("nan") if x is None else float(x)


class DatasetWriter:
    """Creates (or reopens, for ``--resume``) a store and appends trials to it.

    ``metadata`` must be JSON-ready; it holds the resolved config and is compared on resume:
    resuming a store made with another config is refused. ``force`` replaces an existing store
    (only if it is a letac store or an empty folder: a foreign folder is never deleted). The store
    is marked incomplete until :meth:`finish` (a resumed one again, until it finishes again).
    """

    def __init__(
        self,
        root: str | os.PathLike[str],
        metadata: Mapping[str, Any],
        *,
        force: bool = False,
        resume: bool = False,
    ) -> None:
        import zarr

        self.root = Path(root)
        if force and resume:
            raise InputError("--force and --resume exclude each other; pick one")
        meta = dict(metadata)
        exists = claim_output_dir(self.root, force=force, is_ours=is_letac_store, what="letac dataset")
        if exists and resume:
            stored = read_store_metadata(self.root)
            if stored.get("config") != meta.get("config"):
                raise DataError(
                    f"{self.root}: was written with another config; resume with the same options or --force"
                )
            shutil.rmtree(self.root / ".staging", ignore_errors=True)
            _set_complete(self.root, False)
        elif exists:
            raise DataError(
                f"{self.root}: dataset exists; pass --force to replace it (or --resume, where offered)"
            )
        else:
            self.root.mkdir(parents=True, exist_ok=True)
            root_group = zarr.open_group(str(self.root), mode="w")
            root_group.create_group("trials")
            root_group.attrs.update(
                {"format": FORMAT_NAME, "format_version": FORMAT_VERSION, "metadata": meta, "complete": False}
            )
        self.metadata = meta

    def finish(self) -> None:
        """Mark the store complete: every trial the command planned is written."""
        _set_complete(self.root, True)

    def completed_trial_ids(self) -> set[str]:
        """Ids of the trials already in the store (complete by construction)."""
        return {t for t, _ in _list_trials(self.root)}

    def write(self, trial: TrialData) -> str:
        """Append one trial atomically (see :func:`write_trial`); returns its digest."""
        return write_trial(self.root, trial)


def _list_trials(root: Path) -> list[tuple[str, Path]]:
    tdir = root / "trials"
    if not tdir.is_dir():
        return []
    out = []
    with os.scandir(tdir) as it:
        for e in it:
            if (
                e.is_dir()
                and not e.name.startswith(".")
                and os.path.isfile(os.path.join(e.path, "zarr.json"))
            ):
                out.append((e.name.replace("__", "/"), Path(e.path)))
    out.sort()
    return out


@dataclass(frozen=True)
class StoreLabelOptions:
    """How the reader labels a letac store.

    ``pseudo_labels``: fit no-slip trials per material (False drops them); ``include_empty``:
    keep the no-contact trials; ``pseudo_load``: the load the fit uses ("auto": ``load_n`` where
    every measured trial of the material has one, else ``load_r_mm``).
    """

    pseudo_labels: bool = True
    include_empty: bool = True
    pseudo_load: Literal["auto", "load_n", "load_r_mm"] = "auto"

    def __post_init__(self) -> None:
        require(
            self.pseudo_load in ("auto", "load_n", "load_r_mm"),
            "pseudo_load must be auto, load_n or load_r_mm",
        )


@dataclass
class _TrialIndex:
    trial_id: str
    path: Path
    material: str
    object_name: str
    kind: StoredLabelKind
    p_slip_mm: float
    load_r_mm: float
    digest: str
    vectors: dict[str, NDArray[Any]]


class ZarrGraspDataset:
    """A letac zarr store as a :class:`~letac.datasets.records.GraspDataset`.

    A partial store (a collection or import that stopped early) is refused unless
    ``allow_partial``. ``metadata`` is the store's metadata; ``label_lines`` the per-material
    pseudo-label fits; ``trial_paths`` maps trial ids to their group folders.
    """

    def __init__(
        self,
        root: str | os.PathLike[str],
        options: StoreLabelOptions | None = None,
        *,
        allow_partial: bool = False,
    ) -> None:
        self.root = Path(root)
        if not is_letac_store(self.root):
            raise DataError(f"{self.root}: not a letac dataset (no zarr.json with format {FORMAT_NAME!r})")
        self.metadata = read_store_metadata(self.root)
        #: None, or the line saying this store is partial (see :func:`partial_store_note`).
        self.partial_note = partial_store_note(self.root)
        if self.partial_note is not None and not allow_partial:
            raise DataError(self.partial_note)
        self.options = options or StoreLabelOptions()
        index: list[_TrialIndex] = []
        for trial_id, path in _list_trials(self.root):
            try:
                attrs = _read_attrs(path)
                table = _read_table(path / "per_frame")
                columns = [str(c) for c in attrs["per_frame_columns"]]
                vectors: dict[str, NDArray[Any]] = {
                    name: table[:, columns.index(name)] for name in PER_FRAME_COLUMNS
                }
                vectors["in_contact"] = vectors["in_contact"] > 0.5
            except Exception as exc:  # zarr raises several types for damaged groups
                raise DataError(
                    f"{path}: damaged trial group ({exc}); delete this folder and collect with --resume"
                ) from None
            index.append(
                _TrialIndex(
                    trial_id=str(attrs["trial_id"]),
                    path=path,
                    material=str(attrs["material"]),
                    object_name=str(attrs["object_name"]),
                    kind=_stored_kind(attrs.get("label_kind"), path),
                    p_slip_mm=_float(attrs.get("p_slip_mm")),
                    load_r_mm=_float(attrs.get("load_r_mm")),
                    digest=str(attrs["digest"]),
                    vectors=vectors,
                )
            )
            del trial_id
        if not index:
            raise DataError(f"{self.root}: the dataset holds no trials yet; collect some first")
        self._index = index
        self.label_lines = {}
        records: list[FrameRecord] = []
        locs: list[tuple[int, int]] = []
        opts = self.options
        pseudo: dict[str, tuple[str, Any]] = {}
        for material in sorted({t.material for t in index if t.kind == "no_slip"}):
            if not opts.pseudo_labels:
                break
            measured = [t for t in index if t.material == material and t.kind == "measured"]
            loads_n = (
                np.array([float(np.nanmean(t.vectors["load_n"])) for t in measured])
                if measured
                else np.array([])
            )
            use: str = opts.pseudo_load
            if use == "auto":
                use = "load_n" if measured and bool(np.all(np.isfinite(loads_n))) else "load_r_mm"
            x = loads_n if use == "load_n" else np.array([t.load_r_mm for t in measured])
            line = fit_load_line(
                x, np.array([t.p_slip_mm for t in measured]), what=f"{self.root}: material {material}"
            )
            self.label_lines[material] = line
            pseudo[material] = (use, line)
        for ti, t in enumerate(index):
            if t.kind == "empty" and not opts.include_empty:
                continue
            if t.kind == "no_slip" and not opts.pseudo_labels:
                continue
            v = t.vectors
            n = len(v["width_mm"])
            labels = np.asarray(v["label_mm"], dtype=np.float64)
            kind: LabelKind
            if t.kind == "no_slip":
                use, line = pseudo[t.material]
                load = float(np.nanmean(v["load_n"])) if use == "load_n" else t.load_r_mm
                labels = np.full(n, line.predict_mm(load))
                kind = "pseudo"
            else:
                kind = t.kind
            for k in range(n):
                records.append(
                    FrameRecord(
                        t.trial_id,
                        t.material,
                        k,
                        float(v["width_mm"][k]),
                        float(v["velocity_mm_s"][k]),
                        float(labels[k]),
                        float(v["load_n"][k]),
                        t.load_r_mm,
                        bool(v["in_contact"][k]),
                        kind,
                        t.object_name,
                    )
                )
                locs.append((ti, k))
        if not records:
            raise DataError(f"{self.root}: every trial was excluded by the label options; relax them")
        self.records: Sequence[FrameRecord] = records
        self._locs = locs
        self.trial_paths = {t.trial_id: t.path for t in index}
        self._arrays: OrderedDict[int, Any] = OrderedDict()
        self._references: dict[str, NDArray[np.uint8]] = {}
        first = self.image(0)
        self.image_shape: tuple[int, int] = (int(first.shape[0]), int(first.shape[1]))

    def _frames_array(self, ti: int) -> Any:
        arr = self._arrays.get(ti)
        if arr is None:
            arr = _open_frames(self._index[ti].path / "frames")
            self._arrays[ti] = arr
            if len(self._arrays) > 256:
                self._arrays.popitem(last=False)
        else:
            self._arrays.move_to_end(ti)
        return arr

    def image(self, index: int) -> NDArray[np.uint8]:
        """RGB frame (H, W, 3) uint8 of record ``index``."""
        ti, k = self._locs[index]
        out: NDArray[np.uint8] = np.asarray(self._frames_array(ti)[k])
        return out

    def trial_frames(self, trial_id: str, count: int | None = None) -> NDArray[np.uint8]:
        """The frames (T, H, W, 3) of one trial, in recording order: all, or the first ``count``
        (only those are read)."""
        for ti, t in enumerate(self._index):
            if t.trial_id == trial_id:
                frames = self._frames_array(ti)
                out: NDArray[np.uint8] = np.asarray(frames[...] if count is None else frames[:count])
                return out
        raise InputError(f"no trial {trial_id!r} in {self.root}; list them with `letac dataset info`")

    def truth(self, trial_id: str) -> dict[str, NDArray[np.float64]]:
        """Per-frame ground truth arrays of a trial (empty dict when the store has none)."""

        path = self.trial_paths[trial_id]
        names = [str(c) for c in _read_attrs(path).get("truth_columns", [])]
        if not names:
            return {}
        table = _read_table(path / "truth")
        return {name: table[:, i].copy() for i, name in enumerate(names)}

    @staticmethod
    def _stored_reference(path: Path) -> NDArray[np.uint8] | None:
        array_dir = path / "reference"
        if not (array_dir / "zarr.json").is_file():
            return None
        out: NDArray[np.uint8] = np.asarray(_open_frames(array_dir)[0], dtype=np.uint8)
        return out

    def reference_image(self, trial_id: str) -> NDArray[np.uint8]:
        """The no-contact frame (H, W, 3) uint8 of trial ``trial_id``'s sensor, as the collection
        recorded it; DataError where the store has none (written before letac recorded them)."""
        path = self.trial_paths.get(trial_id)
        if path is None:
            raise InputError(f"no trial {trial_id!r} in {self.root}; list them with `letac dataset info`")
        cached = self._references.get(trial_id)
        if cached is None:
            cached = self._stored_reference(path)
            if cached is None:
                raise DataError(
                    f"{self.root}: trial {trial_id} records no no-contact reference frame (the store "
                    "predates them or was imported without one), which a difference-input model "
                    "needs; collect it again with `letac collect`"
                )
            self._references[trial_id] = cached
        return cached

    def trial_attrs(self, trial_id: str) -> dict[str, Any]:
        """The stored attributes (label kind, digest, extra metadata) of a trial."""
        return _read_attrs(self.trial_paths[trial_id])

    def stored_trial_ids(self) -> list[str]:
        """Every trial id in the store (empty and no-slip trials too, whatever the label options)."""
        return [t.trial_id for t in self._index]

    def trial_data(self, trial_id: str) -> TrialData:
        """One trial exactly as it was written (frames, per-frame table, truth, attributes): its
        :meth:`TrialData.digest` equals the stored one. For export and conversion."""
        for ti, t in enumerate(self._index):
            if t.trial_id != trial_id:
                continue
            attrs = _read_attrs(t.path)
            v = t.vectors
            return TrialData(
                trial_id=t.trial_id,
                material=t.material,
                object_name=t.object_name,
                label_kind=t.kind,
                frames=np.asarray(self._frames_array(ti)[...]),
                width_mm=np.asarray(v["width_mm"], dtype=np.float64),
                velocity_mm_s=np.asarray(v["velocity_mm_s"], dtype=np.float64),
                label_mm=np.asarray(v["label_mm"], dtype=np.float64),
                load_n=np.asarray(v["load_n"], dtype=np.float64),
                in_contact=np.asarray(v["in_contact"], dtype=bool),
                time_s=np.asarray(v["time_s"], dtype=np.float64),
                load_r_mm=t.load_r_mm,
                p_slip_mm=t.p_slip_mm,
                truth=self.truth(trial_id),
                extra=dict(attrs.get("extra") or {}),
                reference=self._stored_reference(t.path),
            )
        raise InputError(f"no trial {trial_id!r} in {self.root}; list them with `letac dataset info`")

    def trial_ids(self) -> list[str]:
        """Trial ids present in the records, sorted."""
        return sorted({r.trial_id for r in self.records})

    def trial_digests(self) -> dict[str, str]:
        """Stored content digest of every trial in the store."""
        return {t.trial_id: t.digest for t in self._index}

    def fingerprint(self) -> str:
        """sha256 over the label options and every trial's content digest (sorted by id)."""
        h = hashlib.sha256()
        h.update(f"{FORMAT_NAME}.v{FORMAT_VERSION}\n".encode())
        h.update(json.dumps(to_mapping(self.options), sort_keys=True).encode())
        for t in sorted(self._index, key=lambda t: t.trial_id):
            h.update(f"{t.trial_id}|{t.digest}\n".encode())
        return h.hexdigest()

    def __len__(self) -> int:
        return len(self.records)
