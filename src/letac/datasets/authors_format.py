"""Reader of the LeTac-MPC authors' released data set (Xu & She, IEEE T-RO 2024).

Layout (``<root>/<object>/tr_<trial>_dp_<stage>_<objname>_x_<x>_y_<y>_gp_<width>/
gp_<width>_frame<k>.jpg`` plus ``<root>/<object>.npy`` holding ``{trial id: p_slip mm}``), and the
labelling rules the authors' training script applies, each a field of :class:`AuthorsLabelOptions`:

* a labelled trial whose label is at or above the cut-off (25 mm; 11.5 mm for ``gel`` and
  ``hard_rubber``) is dropped entirely (their script neither keeps nor pseudo-labels it);
* an unlabelled trial gets a pseudo-label from a per-object least-squares line of p_slip on
  r = sqrt(x^2 + y^2) (mm), fitted over the kept labelled *frames* (so a trial weighs by its
  frame count, as in their script);
* ``empty`` frames: p = 30 mm, label 28.5 + U(-0.5, 0.5) mm, v = (label - 30) / 3 mm/s;
* contact frames: v ~ U(-1, 1) mm/s; p is the width in the frame's file name.

The sensor's no-contact reference (:meth:`AuthorsDataset.reference_image`, what a
difference-input model subtracts) is the per-pixel median of the ``empty`` folder's frames
(one sensor recorded every trial), whatever the labelling options keep.

The random draws come from a generator seeded by ``(seed, crc32(trial id))``: the same seed gives
the same labels bit for bit, and a trial's draws do not depend on which other trials are present.
Files are indexed once with ``os.scandir``; JPEGs are decoded on demand (OpenCV, returned RGB).

Symbols (paper -> code -> unit): p_n -> width_mm (mm); v_n -> velocity_mm_s (mm/s);
p_slip -> p_slip_mm (mm); r -> load_r_mm (mm); dx, dy -> offset_x_mm, offset_y_mm (mm).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.config import require, to_mapping
from letac.datasets.labels import EmptyFrameRule, contact_velocities_mm_s, empty_frame_labels, fit_load_line
from letac.datasets.records import FrameRecord, LabelKind
from letac.errors import DataError

__all__ = [
    "AuthorsDataset",
    "AuthorsLabelOptions",
    "AuthorsTrial",
    "index_authors_folder",
    "is_authors_folder",
    "material_of_object",
]

_TRIAL_DIR = re.compile(
    r"^tr_(?P<trial>\d+)_dp_(?P<stage>\d+)_(?P<objname>.+?)_x_(?P<x>[-+0-9.eE]+)_y_(?P<y>[-+0-9.eE]+)"
    r"_gp_(?P<gp>[-+0-9.eE]+)$"
)
_FRAME_FILE = re.compile(r"^gp_(?P<gp>[-+0-9.eE]+)_frame(?P<k>\d+)\.jpe?g$", re.IGNORECASE)
_EMPTY_OBJECT = "empty"
#: At most this many ``empty`` frames (evenly spaced, an odd count so the median is a frame value)
#: make the no-contact reference.
REFERENCE_MAX_FRAMES = 255


def material_of_object(object_name: str) -> str:
    """Material of an authors' object folder: the name without a trailing ``_<n>`` copy number."""
    return re.sub(r"_\d+$", "", object_name)


@dataclass(frozen=True)
class AuthorsLabelOptions:
    """The authors' labelling rules as options (defaults reproduce their training script).

    ``label_cutoff_mm``: labelled trials with p_slip >= this are dropped; ``low_cutoff_materials``
    use ``low_cutoff_mm`` instead. ``pseudo_labels``: False drops unlabelled trials instead of
    fitting them. ``include_empty``: keep the no-contact frames. ``contact_velocity_max_mm_s``:
    half-width of the uniform training velocity of contact frames. ``empty``: the no-contact rule.
    """

    label_cutoff_mm: float = 25.0
    low_cutoff_mm: float = 11.5
    low_cutoff_materials: tuple[str, ...] = ("gel", "hard_rubber")
    pseudo_labels: bool = True
    include_empty: bool = True
    contact_velocity_max_mm_s: float = 1.0
    empty: EmptyFrameRule = field(default_factory=EmptyFrameRule)

    def __post_init__(self) -> None:
        require(self.label_cutoff_mm > 0.0, "label_cutoff_mm must be > 0")
        require(self.low_cutoff_mm > 0.0, "low_cutoff_mm must be > 0")
        require(self.contact_velocity_max_mm_s >= 0.0, "contact_velocity_max_mm_s must be >= 0")

    def cutoff_mm(self, material: str) -> float:
        """Label cut-off for ``material``."""
        return self.low_cutoff_mm if material in self.low_cutoff_materials else self.label_cutoff_mm


@dataclass(frozen=True)
class AuthorsTrial:
    """One trial as found on disk: its frames in recording order and the leader offsets."""

    object_name: str
    trial_number: int
    offset_x_mm: float
    offset_y_mm: float
    frame_paths: tuple[str, ...]  # relative to the root
    frame_widths_mm: tuple[float, ...]

    @property
    def trial_id(self) -> str:
        """``"<object>/tr_<n>"``, unique in the data set."""
        return f"{self.object_name}/tr_{self.trial_number}"

    @property
    def load_r_mm(self) -> float:
        """r = sqrt(dx^2 + dy^2), the authors' load measure in mm."""
        return float(np.hypot(self.offset_x_mm, self.offset_y_mm))


def _object_dirs(root: Path) -> list[os.DirEntry[str]]:
    try:
        entries = sorted((e for e in os.scandir(root) if e.is_dir()), key=lambda e: e.name)
    except FileNotFoundError:
        raise DataError(f"{root}: no such folder; check the path") from None
    except NotADirectoryError:
        raise DataError(f"{root}: not a folder; give the folder that holds the object folders") from None
    return [e for e in entries if not e.name.startswith(".")]


def is_authors_folder(root: str | os.PathLike[str]) -> bool:
    """True when ``root`` looks like the authors' layout (an object folder with ``tr_..._dp_...`` trials)."""
    p = Path(root)
    if not p.is_dir():
        return False
    for obj in _object_dirs(p):
        with os.scandir(obj.path) as it:
            for e in it:
                if e.is_dir() and _TRIAL_DIR.match(e.name):
                    return True
    return False


def index_authors_folder(root: str | os.PathLike[str]) -> list[AuthorsTrial]:
    """All trials under ``root``, sorted by object, trial number; frames by stage then frame number."""
    base = Path(root)
    trials: list[AuthorsTrial] = []
    for obj in _object_dirs(base):
        stages: dict[int, list[tuple[int, str, float, float, list[tuple[int, str, float]]]]] = {}
        with os.scandir(obj.path) as it:
            subdirs = sorted((e for e in it if e.is_dir()), key=lambda e: e.name)
        for d in subdirs:
            m = _TRIAL_DIR.match(d.name)
            if m is None:
                raise DataError(
                    f"{d.path}: folder name is not tr_<n>_dp_<stage>_<obj>_x_<x>_y_<y>_gp_<w>; "
                    "remove it or fix the name"
                )
            frames: list[tuple[int, str, float]] = []
            with os.scandir(d.path) as fit:
                for f in fit:
                    fm = _FRAME_FILE.match(f.name)
                    if fm is None:
                        continue
                    frames.append(
                        (int(fm.group("k")), f"{obj.name}/{d.name}/{f.name}", float(fm.group("gp")))
                    )
            frames.sort()
            stages.setdefault(int(m.group("trial")), []).append(
                (int(m.group("stage")), d.name, float(m.group("x")), float(m.group("y")), frames)
            )
        for number in sorted(stages):
            parts = sorted(stages[number])
            xs = {p[2] for p in parts}
            ys = {p[3] for p in parts}
            if len(xs) != 1 or len(ys) != 1:
                raise DataError(
                    f"{obj.path}: trial {number} has stages with different x/y offsets; fix the folder names"
                )
            paths = tuple(f[1] for p in parts for f in p[4])
            widths = tuple(f[2] for p in parts for f in p[4])
            if not paths:
                raise DataError(f"{obj.path}: trial {number} has no JPEG frames; remove its empty folders")
            trials.append(AuthorsTrial(obj.name, number, xs.pop(), ys.pop(), paths, widths))
    if not trials:
        raise DataError(
            f"{base}: no tr_<n>_dp_<stage>_... trial folders found; this is not the authors' data layout"
        )
    return trials


def _load_labels(root: Path, object_name: str) -> dict[int, float]:
    path = root / f"{object_name}.npy"
    if not path.is_file():
        return {}
    try:
        raw: Any = np.load(path, allow_pickle=True)[()]
    except Exception as exc:  # a corrupt pickle can raise many types
        raise DataError(f"{path}: cannot read the label dict ({exc}); replace the file") from None
    if not isinstance(raw, dict):
        raise DataError(f"{path}: expected a dict {{trial id: p_slip mm}}; replace the file")
    try:
        return {int(k): float(v) for k, v in raw.items()}
    except (TypeError, ValueError):
        raise DataError(f"{path}: trial ids must be integers and labels numbers; fix the file") from None


def _trial_rng(seed: int, trial_id: str) -> np.random.Generator:
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(trial_id.encode("utf-8"))])


class AuthorsDataset:
    """The authors' folders as a :class:`~letac.datasets.records.GraspDataset` (labels per options).

    ``trials`` lists the kept trials; ``dropped`` maps dropped trial ids to the reason.
    ``label_lines`` holds the per-object pseudo-label fit (slope in mm per mm of r).
    """

    def __init__(
        self, root: str | os.PathLike[str], options: AuthorsLabelOptions | None = None, *, seed: int = 0
    ) -> None:
        self.root = Path(root)
        self.options = options or AuthorsLabelOptions()
        self.seed = int(seed)
        all_trials = index_authors_folder(self.root)
        self.dropped: dict[str, str] = {}
        self.label_lines = {}
        records: list[FrameRecord] = []
        paths: list[str] = []
        kept: list[AuthorsTrial] = []
        by_object: dict[str, list[AuthorsTrial]] = {}
        for t in all_trials:
            by_object.setdefault(t.object_name, []).append(t)
        opts = self.options
        for object_name, trials in by_object.items():
            material = material_of_object(object_name)
            rng_draw = _trial_rng
            if object_name == _EMPTY_OBJECT:
                if not opts.include_empty:
                    for t in trials:
                        self.dropped[t.trial_id] = "empty frames excluded by options"
                    continue
                for t in trials:
                    rng = rng_draw(self.seed, t.trial_id)
                    labels, vels = empty_frame_labels(len(t.frame_paths), opts.empty, rng)
                    for k, rel in enumerate(t.frame_paths):
                        records.append(
                            FrameRecord(
                                t.trial_id,
                                material,
                                k,
                                opts.empty.width_mm,
                                float(vels[k]),
                                float(labels[k]),
                                float("nan"),
                                t.load_r_mm,
                                False,
                                "empty",
                                object_name,
                            )
                        )
                        paths.append(rel)
                    kept.append(t)
                continue
            labels_by_trial = _load_labels(self.root, object_name)
            cutoff = opts.cutoff_mm(material)
            measured: list[tuple[AuthorsTrial, float, LabelKind]] = []
            pending: list[AuthorsTrial] = []
            for t in trials:
                label = labels_by_trial.get(t.trial_number)
                if label is None:
                    if opts.pseudo_labels:
                        pending.append(t)
                    else:
                        self.dropped[t.trial_id] = "no label (pseudo-labels disabled)"
                elif label >= cutoff:
                    self.dropped[t.trial_id] = f"label {label:.3f} mm >= cut-off {cutoff} mm"
                else:
                    measured.append((t, label, "measured"))
            if pending:
                line = fit_load_line(
                    np.array([t.load_r_mm for t, _, _ in measured]),
                    np.array([lab for _, lab, _ in measured]),
                    np.array([len(t.frame_paths) for t, _, _ in measured], dtype=np.float64),
                    what=f"{self.root / object_name}",
                )
                self.label_lines[object_name] = line
                measured.extend((t, line.predict_mm(t.load_r_mm), "pseudo") for t in pending)
            measured.sort(key=lambda item: item[0].trial_number)
            for t, label, kind in measured:
                rng = rng_draw(self.seed, t.trial_id)
                vels = contact_velocities_mm_s(len(t.frame_paths), opts.contact_velocity_max_mm_s, rng)
                for k, (rel, width) in enumerate(zip(t.frame_paths, t.frame_widths_mm, strict=True)):
                    records.append(
                        FrameRecord(
                            t.trial_id,
                            material,
                            k,
                            width,
                            float(vels[k]),
                            float(label),
                            float("nan"),
                            t.load_r_mm,
                            True,
                            kind,
                            object_name,
                        )
                    )
                    paths.append(rel)
                kept.append(t)
        if not records:
            raise DataError(f"{self.root}: every trial was dropped by the labelling options; relax them")
        self.records: Sequence[FrameRecord] = records
        self.trials: list[AuthorsTrial] = kept
        self._paths = paths
        empties = [t for t in all_trials if t.object_name == _EMPTY_OBJECT]
        self._empty_paths = [rel for t in empties for rel in t.frame_paths]
        self._reference: NDArray[np.uint8] | None = None
        first = self.image(0)
        self.image_shape: tuple[int, int] = (int(first.shape[0]), int(first.shape[1]))
        self._fingerprint: str | None = None

    def image_path(self, index: int) -> Path:
        """Absolute path of the JPEG behind record ``index``."""
        return self.root / self._paths[index]

    def image(self, index: int) -> NDArray[np.uint8]:
        """Decoded RGB frame (H, W, 3) uint8 of record ``index``."""
        return self._decode(self.image_path(index))

    def reference_image(self, trial_id: str) -> NDArray[np.uint8]:
        """The sensor's no-contact frame (H, W, 3) uint8: the per-pixel median of (at most
        ``REFERENCE_MAX_FRAMES``, evenly spaced) ``empty`` frames; the same for every trial (one
        sensor recorded them all). DataError when the folder has no ``empty`` frames."""
        del trial_id  # one sensor, one reference
        if self._reference is None:
            paths = self._empty_paths
            if not paths:
                raise DataError(
                    f"{self.root}: no '{_EMPTY_OBJECT}' folder of no-contact frames, so the sensor's "
                    "reference frame is unknown (a difference-input model needs it); add the sensor's "
                    "no-contact recording as an 'empty' folder"
                )
            count = min(len(paths), REFERENCE_MAX_FRAMES)
            count -= 1 - count % 2  # odd
            picks = np.linspace(0, len(paths) - 1, count).round().astype(int)
            stack = np.stack([self._decode(self.root / paths[i]) for i in picks])
            self._reference = np.median(stack, axis=0).round().astype(np.uint8)
        return self._reference

    @staticmethod
    def _decode(path: Path) -> NDArray[np.uint8]:
        import cv2

        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DataError(f"{path}: cannot decode the JPEG; the file is missing or corrupt")
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        return np.asarray(rgb, dtype=np.uint8)

    def trial_ids(self) -> list[str]:
        """Kept trial ids, sorted."""
        return sorted({r.trial_id for r in self.records})

    def fingerprint(self) -> str:
        """sha256 over the options, seed, every record and every file's relative path and size."""
        if self._fingerprint is None:
            h = hashlib.sha256()
            h.update(b"letac.authors-format.v1\n")
            h.update(
                json.dumps({"options": to_mapping(self.options), "seed": self.seed}, sort_keys=True).encode()
            )
            for rec, rel in zip(self.records, self._paths, strict=True):
                size = os.stat(self.root / rel).st_size
                h.update(f"{rel}|{size}|{rec!r}\n".encode())
            for obj in sorted({t.object_name for t in self.trials}):
                npy = self.root / f"{obj}.npy"
                if npy.is_file():
                    h.update(npy.read_bytes())
            self._fingerprint = h.hexdigest()
        return self._fingerprint

    def __len__(self) -> int:
        return len(self.records)
