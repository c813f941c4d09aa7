"""A letac store as a LeRobot dataset (format v3.0, as lerobot 0.6 writes it), and back.

``letac dataset export --format lerobot SRC DST`` and ``letac dataset import --format lerobot``.
Written with pyarrow (parquet tables) and imageio-ffmpeg (H.264 video); lerobot itself is not
needed. One trial is one episode; the layout under DST::

    meta/info.json                                  codebase_version "v3.0", fps, features, totals
    meta/stats.json                                 min/max/mean/std/count/q01..q99 per feature
    meta/tasks.parquet                              task (index) -> task_index, one per object
    meta/episodes/chunk-000/file-000.parquet        one row per episode: length, tasks, where its
                                                    rows and video frames are, its stats, and
                                                    letac/trial_id, letac/extra_json,
                                                    letac/reference_png,
                                                    letac/truth_columns
    meta/letac/references/episode-NNNNNN.png        a trial's no-contact reference frame (lossless;
                                                    what a difference-input model subtracts), where
                                                    the store recorded one
    data/chunk-000/file-000.parquet                 one row per frame (the features below)
    videos/observation.images.tactile/chunk-000/file-000.mp4
                                                    the tactile frames of the episodes, one after
                                                    the other (episode e spans from_timestamp ..
                                                    to_timestamp of its file)

Features (units in names; float64 so numbers read back exactly; the image through the codec):

    observation.images.tactile  video (H, W, 3)   the tactile camera frame (H.264, yuv420p)
    observation.state           float64 (3,)      width_mm, velocity_mm_s (the training velocity
                                                  input v), force_n (the simulator's grip force,
                                                  truth column grip_force_n, where recorded, else nan)
    label.p_slip_mm             float64 (1,)      p_slip of the frame (the training label; nan for
                                                  no-slip trials, whose pseudo-label is fitted on read)
    observation.load_n          float64 (1,)      external load (nan where unknown)
    observation.in_contact      bool (1,)
    letac.time_s                float64 (1,)      capture time from the trial's start (nan if unknown)
    trial.trial_id / material / object_name / label_kind     string (1,)  per-trial metadata
    trial.load_r_mm, trial.p_slip_mm                         float64 (1,)
    trial.seed                                                int64 (1,)   (-1 where none recorded)
    truth.<name>                float64 (1,)      simulator ground truth columns (the union over the
                                                  trials; nan in a trial without it, whose episode row
                                                  lists the columns it had in letac/truth_columns)

plus LeRobot's own timestamp (frame_index / fps), frame_index, episode_index, index, task_index.
Files roll over to a new ``file-NNN`` (and ``chunk-NNN`` after 1000 files) every
``frames_per_file`` frames. Everything is written into a temporary folder beside DST and renamed
into place at the end, so DST is complete or absent.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.config import atomic_write_text
from letac.datasets.store import DatasetWriter, TrialData, ZarrGraspDataset, code_version, is_letac_store
from letac.errors import DataError, InputError

__all__ = [
    "CODEBASE_VERSION",
    "IMAGE_KEY",
    "LeRobotExport",
    "export_lerobot",
    "import_lerobot",
    "is_lerobot_dataset",
]

CODEBASE_VERSION = "v3.0"
IMAGE_KEY = "observation.images.tactile"
STATE_NAMES = ("width_mm", "velocity_mm_s", "force_n")
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
#: A trial's no-contact reference frame (lossless PNG), where the store recorded one.
REFERENCE_PATH = "meta/letac/references/episode-{episode_index:06d}.png"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
#: Truth columns tried, in order, for the state's force_n (the simulator's noise-free grip force).
FORCE_TRUTH_COLUMNS = ("grip_force_n", "true_force_n", "normal_force_n")
_LABEL_KINDS = ("measured", "pseudo", "empty", "no_slip")
_STRING_FEATURES = ("trial.trial_id", "trial.material", "trial.object_name", "trial.label_kind")
_DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}


def _pa() -> Any:
    try:
        import pyarrow as pa
    except ImportError:  # pragma: no cover - pyarrow is a dependency of letac
        raise DataError("the LeRobot format needs pyarrow; reinstall letac (`make venv`)") from None
    return pa


def is_lerobot_dataset(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` holds ``meta/info.json`` with a LeRobot ``codebase_version``."""
    info = Path(path) / "meta" / "info.json"
    if not info.is_file():
        return False
    try:
        return str(json.loads(info.read_text()).get("codebase_version", "")).startswith("v")
    except (OSError, ValueError):
        return False


@dataclass(frozen=True)
class LeRobotExport:
    """What :func:`export_lerobot` wrote: the root, ``meta/info.json``'s content, and counts."""

    root: Path
    info: dict[str, Any]
    episodes: int
    frames: int


def _task_of(object_name: str, material: str, label_kind: str) -> str:
    """The episode's task text (LeRobot keys tasks by natural-language strings)."""
    if label_kind == "empty":
        return "no contact: the gripper open, nothing between the fingers"
    what = object_name if object_name == material else f"{object_name} ({material})"
    return f"grasp the {what} and hold it without slip"


def _seed_of(extra: Mapping[str, Any]) -> int:
    seed = extra.get("seed")
    return int(seed) if isinstance(seed, int) and not isinstance(seed, bool) else -1


def _force_of(trial: TrialData) -> NDArray[np.float64]:
    for name in FORCE_TRUTH_COLUMNS:
        if name in trial.truth:
            return np.asarray(trial.truth[name], dtype=np.float64)
    return np.full(trial.n_frames, np.nan)


def _infer_fps(time_s: NDArray[np.float64]) -> int | None:
    dt = np.diff(time_s[np.isfinite(time_s)])
    dt = dt[dt > 0]
    if dt.size == 0:
        return None
    return max(1, round(1.0 / float(np.median(dt))))


def _stats(values: NDArray[Any], image: bool = False) -> dict[str, Any]:
    """LeRobot's per-feature statistics: min, max, mean, std, count and the q01..q99 quantiles.

    Numeric features reduce over frames (axis 0, NaNs ignored); images per channel, scaled to
    [0, 1], kept as (3, 1, 1) like lerobot's image stats.
    """
    if image:
        x = values.reshape(-1, 3).astype(np.float64) / 255.0
        count = int(values.shape[0])
    else:
        x = values.astype(np.float64).reshape(values.shape[0], -1)
        count = int(values.shape[0])
    with np.errstate(all="ignore"):
        finite = np.where(np.isfinite(x), x, np.nan)
        allnan = np.all(np.isnan(finite), axis=0)
        safe = np.where(allnan[None, :], 0.0, finite)
        out: dict[str, Any] = {
            "min": np.nanmin(safe, axis=0),
            "max": np.nanmax(safe, axis=0),
            "mean": np.nanmean(safe, axis=0),
            "std": np.nanstd(safe, axis=0),
        }
        for q in QUANTILES:
            out[f"q{round(q * 100):02d}"] = np.nanquantile(safe, q, axis=0)
    shaped: dict[str, Any] = {}
    for k, v in out.items():
        v = np.where(allnan, np.nan, v)
        shaped[k] = v.reshape(3, 1, 1).tolist() if image else v.tolist()
    shaped["count"] = [count]
    return shaped


def _json_clean(value: Any) -> Any:
    """NaN -> None recursively (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: _json_clean(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class _VideoWriter:
    """An H.264 stream of RGB frames into one MP4 (imageio-ffmpeg): a keyframe every 2 frames like
    lerobot's encoder (a reader seeks to any frame cheaply), one on every episode's first frame
    (``keyframe_frames``) and no B-frames, so an episode's samples can be cut out of the file
    without re-encoding (Rerun's LeRobot reader does so)."""

    def __init__(
        self, path: Path, width: int, height: int, fps: int, crf: int, keyframe_frames: Sequence[int]
    ) -> None:
        import imageio_ffmpeg

        if width % 2 or height % 2:
            raise InputError(f"frames of {height}x{width} px: yuv420p video needs even sizes")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.frames = 0
        self._gen = imageio_ffmpeg.write_frames(
            str(path),
            (width, height),
            fps=fps,
            codec="libx264",
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            quality=None,
            macro_block_size=1,
            ffmpeg_log_level="error",
            output_params=[
                "-crf",
                str(crf),
                "-g",
                "2",
                "-bf",
                "0",
                "-preset",
                "medium",
                "-force_key_frames",
                # half a frame early: ffmpeg forces the first frame at or after each time, and a
                # rounded-up time would land on the frame after the episode's first
                ",".join(f"{max(k - 0.5, 0.0) / fps:.6f}" for k in keyframe_frames) or "0",
                "-forced-idr",
                "1",
            ],
        )
        self._gen.send(None)

    def write(self, frames: NDArray[np.uint8]) -> None:
        for f in frames:
            self._gen.send(np.ascontiguousarray(f))
        self.frames += int(frames.shape[0])

    def close(self) -> None:
        self._gen.close()


def _features(height: int, width: int, fps: int, truth_names: Sequence[str]) -> dict[str, dict[str, Any]]:
    scalar = {"shape": [1], "names": None}
    feats: dict[str, dict[str, Any]] = {
        IMAGE_KEY: {
            "dtype": "video",
            "shape": [height, width, 3],
            "names": ["height", "width", "channels"],
            "info": {
                "video.height": height,
                "video.width": width,
                "video.codec": "h264",
                "video.pix_fmt": "yuv420p",
                "video.fps": fps,
                "video.channels": 3,
                "has_audio": False,
                "is_depth_map": False,
            },
        },
        "observation.state": {"dtype": "float64", "shape": [3], "names": list(STATE_NAMES)},
        "label.p_slip_mm": {"dtype": "float64", **scalar},
        "observation.load_n": {"dtype": "float64", **scalar},
        "observation.in_contact": {"dtype": "bool", **scalar},
        "letac.time_s": {"dtype": "float64", **scalar},
    }
    for name in _STRING_FEATURES:
        feats[name] = {"dtype": "string", **scalar}
    feats["trial.load_r_mm"] = {"dtype": "float64", **scalar}
    feats["trial.p_slip_mm"] = {"dtype": "float64", **scalar}
    feats["trial.seed"] = {"dtype": "int64", **scalar}
    for name in truth_names:
        feats[f"truth.{name}"] = {"dtype": "float64", **scalar}
    feats.update({k: dict(v) for k, v in _DEFAULT_FEATURES.items()})
    return feats


def _columns(
    trial: TrialData, episode: int, start_index: int, task_index: int, fps: int, truth_names: Sequence[str]
) -> dict[str, NDArray[Any]]:
    """The data-table columns of one episode (non-video features)."""
    n = trial.n_frames
    state = np.stack([trial.width_mm, trial.velocity_mm_s, _force_of(trial)], axis=1).astype(np.float64)
    cols: dict[str, NDArray[Any]] = {
        "observation.state": state,
        "label.p_slip_mm": np.asarray(trial.label_mm, dtype=np.float64),
        "observation.load_n": np.asarray(trial.load_n, dtype=np.float64),
        "observation.in_contact": np.asarray(trial.in_contact, dtype=bool),
        "letac.time_s": np.asarray(trial.time_s, dtype=np.float64),
        "trial.trial_id": np.array([trial.trial_id] * n, dtype=object),
        "trial.material": np.array([trial.material] * n, dtype=object),
        "trial.object_name": np.array([trial.object_name] * n, dtype=object),
        "trial.label_kind": np.array([trial.label_kind] * n, dtype=object),
        "trial.load_r_mm": np.full(n, float(trial.load_r_mm)),
        "trial.p_slip_mm": np.full(n, float(trial.p_slip_mm)),
        "trial.seed": np.full(n, _seed_of(trial.extra), dtype=np.int64),
    }
    for name in truth_names:
        values = trial.truth.get(name)
        cols[f"truth.{name}"] = (
            np.asarray(values, dtype=np.float64) if values is not None else np.full(n, np.nan)
        )
    cols["timestamp"] = (np.arange(n) / fps).astype(np.float32)
    cols["frame_index"] = np.arange(n, dtype=np.int64)
    cols["episode_index"] = np.full(n, episode, dtype=np.int64)
    cols["index"] = np.arange(start_index, start_index + n, dtype=np.int64)
    cols["task_index"] = np.full(n, task_index, dtype=np.int64)
    return cols


def _arrow_table(columns: Mapping[str, NDArray[Any]], features: Mapping[str, Mapping[str, Any]]) -> Any:
    pa = _pa()
    arrays = []
    names = []
    for key, ft in features.items():
        if ft["dtype"] == "video":
            continue
        values = columns[key]
        shape = list(ft["shape"])
        if ft["dtype"] == "string":
            arr = pa.array(list(values), type=pa.string())
        elif shape == [1]:
            arr = pa.array(values.reshape(-1), type=pa.from_numpy_dtype(np.dtype(ft["dtype"])))
        else:
            flat = pa.array(values.reshape(-1), type=pa.from_numpy_dtype(np.dtype(ft["dtype"])))
            arr = pa.FixedSizeListArray.from_arrays(flat, int(shape[0]))
        arrays.append(arr)
        names.append(key)
    return pa.Table.from_arrays(arrays, names=names)


def _tasks_table(tasks: Sequence[str]) -> Any:
    """meta/tasks.parquet: ``task_index`` with the task text as the (pandas) index named ``task``,
    as lerobot reads it with ``pandas.read_parquet``."""
    pa = _pa()
    table = pa.Table.from_arrays(
        [pa.array(range(len(tasks)), type=pa.int64()), pa.array(list(tasks), type=pa.string())],
        names=["task_index", "task"],
    )
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})


def _write_parquet(table: Any, path: Path) -> None:
    import pyarrow.parquet as pq

    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, str(path), compression="snappy")


def _read_reference(path: Path) -> NDArray[np.uint8]:
    """A trial's reference frame from the PNG the export wrote (``letac.tactile.inspect.read_rgb``)."""
    from letac.tactile.inspect import read_rgb

    if not path.is_file():
        raise DataError(f"{path}: the trial's reference frame is missing; export the store again")
    return read_rgb(path)


def _image_stats_sample(frames: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Every 4th pixel of at most 100 evenly spaced frames: enough for per-channel statistics."""
    pick = np.unique(np.linspace(0, frames.shape[0] - 1, min(100, frames.shape[0])).round().astype(int))
    return np.ascontiguousarray(frames[pick, ::4, ::4, :])


def _refuse_existing(dst: Path, force: bool) -> None:
    """An existing DST is replaced only with ``force`` and only when it is a LeRobot dataset."""
    if dst.exists() and (not dst.is_dir() or any(dst.iterdir())):
        if not force:
            raise DataError(f"{dst}: exists; pass --force to replace it or choose another destination")
        if not is_lerobot_dataset(dst):
            raise DataError(
                f"{dst}: exists and is not a LeRobot dataset; it is never replaced, choose another path"
            )


def export_lerobot(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    fps: int | None = None,
    force: bool = False,
    crf: int = 18,
    frames_per_file: int = 20_000,
    robot_type: str = "wsg50-gelsight",
    on_trial: Callable[[int, int], None] | None = None,
) -> LeRobotExport:
    """Write the letac store ``src`` (collected, or imported from the authors' folders) as a LeRobot
    v3.0 dataset at ``dst`` (see the module docstring); returns what was written.

    ``fps`` defaults to the frame rate of the trials' capture times; the authors' data has none,
    so it must be given there. ``crf`` is x264's quality (0 lossless .. 51; 18 is visually
    lossless). ``force`` replaces an existing LeRobot dataset at ``dst`` (nothing else).
    """
    if not is_letac_store(src):
        raise DataError(
            f"{src}: not a letac store; export one made by `letac collect` or `letac dataset import-letac`"
        )
    if not 0 <= crf <= 51:
        raise InputError(f"crf {crf}: choose 0 (lossless) .. 51")
    if frames_per_file < 1:
        raise InputError("frames_per_file must be >= 1")
    ds = ZarrGraspDataset(src)
    ids = ds.stored_trial_ids()
    trials_meta = [ds.trial_attrs(t) for t in ids]
    shapes = {tuple(int(x) for x in a.get("image_shape", ds.image_shape)) for a in trials_meta}
    if len(shapes) != 1:
        raise DataError(f"{src}: trials of different image sizes {sorted(shapes)}; export them separately")
    height, width = shapes.pop()
    truth_sets = [set(a.get("truth_columns") or ()) for a in trials_meta]
    truth_names = sorted(set.union(*truth_sets)) if truth_sets else []
    if fps is None:
        first = ds.trial_data(ids[0])
        fps = _infer_fps(first.time_s)
        if fps is None:
            raise InputError(f"{src}: the frames carry no capture times; pass --fps N (frames per second)")
    if fps < 1:
        raise InputError(f"fps {fps}: must be a positive integer")
    out = Path(dst)
    _refuse_existing(out, force)
    tmp = out.parent / f".{out.name}.tmp-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    try:
        lengths = [int(a["n_frames"]) for a in trials_meta]
        info = _write_export(
            ds, ids, lengths, tmp, fps, height, width, truth_names, crf, frames_per_file, robot_type, on_trial
        )
        if out.exists():
            shutil.rmtree(out) if out.is_dir() else out.unlink()
        os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return LeRobotExport(
        root=out, info=info, episodes=int(info["total_episodes"]), frames=int(info["total_frames"])
    )


def _write_export(
    ds: ZarrGraspDataset,
    ids: Sequence[str],
    lengths: Sequence[int],
    root: Path,
    fps: int,
    height: int,
    width: int,
    truth_names: Sequence[str],
    crf: int,
    frames_per_file: int,
    robot_type: str,
    on_trial: Callable[[int, int], None] | None,
) -> dict[str, Any]:
    from letac.tactile.inspect import write_png

    pa = _pa()
    features = _features(height, width, fps, truth_names)
    tasks: dict[str, int] = {}
    episode_rows: list[dict[str, Any]] = []
    data_tables: list[Any] = []
    all_columns: dict[str, list[NDArray[Any]]] = {}
    image_samples: list[NDArray[np.uint8]] = []
    file_counter = 0
    frames_in_file = 0
    video: _VideoWriter | None = None
    total = 0

    def loc(counter: int) -> tuple[int, int]:
        return counter // CHUNKS_SIZE, counter % CHUNKS_SIZE

    def flush_data() -> None:
        if data_tables:
            c, f = loc(file_counter)
            _write_parquet(
                pa.concat_tables(data_tables), root / DATA_PATH.format(chunk_index=c, file_index=f)
            )
            data_tables.clear()

    # which file each episode goes to, and where in it it starts (frames), planned up front so the
    # encoder knows every episode start (a keyframe there)
    plan: list[tuple[int, int]] = []
    for n in lengths:
        if frames_in_file > 0 and frames_in_file + n > frames_per_file:
            file_counter += 1
            frames_in_file = 0
        plan.append((file_counter, frames_in_file))
        frames_in_file += n
    file_counter, frames_in_file = 0, 0
    for episode, tid in enumerate(ids):
        trial = ds.trial_data(tid)
        if trial.frames.shape[1:3] != (height, width):
            raise DataError(f"trial {tid}: frames of {trial.frames.shape[1:3]}, the others {(height, width)}")
        if trial.n_frames != lengths[episode]:
            raise DataError(f"trial {tid}: {trial.n_frames} frames, its attributes say {lengths[episode]}")
        if video is not None and plan[episode][0] != file_counter:
            video.close()
            flush_data()
            file_counter = plan[episode][0]
            frames_in_file = 0
            video = None
        chunk, file = loc(file_counter)
        if video is None:
            video = _VideoWriter(
                root / VIDEO_PATH.format(video_key=IMAGE_KEY, chunk_index=chunk, file_index=file),
                width,
                height,
                fps,
                crf,
                [start for f, start in plan if f == file_counter],
            )
        task = _task_of(trial.object_name, trial.material, trial.label_kind)
        task_index = tasks.setdefault(task, len(tasks))
        cols = _columns(trial, episode, total, task_index, fps, truth_names)
        data_tables.append(_arrow_table(cols, features))
        from_ts = frames_in_file / fps
        video.write(trial.frames)
        sample = _image_stats_sample(trial.frames)
        image_samples.append(sample)
        reference_path = ""
        if trial.reference is not None:
            reference_path = REFERENCE_PATH.format(episode_index=episode)
            write_png(root / reference_path, trial.reference)
        row: dict[str, Any] = {
            "episode_index": episode,
            "tasks": [task],
            "length": trial.n_frames,
            "data/chunk_index": chunk,
            "data/file_index": file,
            "dataset_from_index": total,
            "dataset_to_index": total + trial.n_frames,
            f"videos/{IMAGE_KEY}/chunk_index": chunk,
            f"videos/{IMAGE_KEY}/file_index": file,
            f"videos/{IMAGE_KEY}/from_timestamp": from_ts,
            f"videos/{IMAGE_KEY}/to_timestamp": from_ts + trial.n_frames / fps,
            "meta/episodes/chunk_index": 0,
            "meta/episodes/file_index": 0,
            "letac/trial_id": trial.trial_id,
            "letac/extra_json": json.dumps(_json_clean(dict(trial.extra)), sort_keys=True),
            "letac/truth_columns": sorted(trial.truth),
            "letac/reference_png": reference_path,
        }
        for key, ft in features.items():
            if ft["dtype"] == "string":
                continue
            if ft["dtype"] == "video":
                st = _stats(sample, image=True)
            else:
                st = _stats(np.asarray(cols[key]))
                all_columns.setdefault(key, []).append(np.asarray(cols[key]))
            for name, value in st.items():
                row[f"stats/{key}/{name}"] = value
        episode_rows.append(row)
        frames_in_file += trial.n_frames
        total += trial.n_frames
        if on_trial is not None:
            on_trial(episode + 1, len(ids))
    if video is not None:
        video.close()
    flush_data()

    _write_parquet(
        pa.Table.from_pylist(episode_rows), root / EPISODES_PATH.format(chunk_index=0, file_index=0)
    )
    _write_parquet(_tasks_table(list(tasks)), root / "meta" / "tasks.parquet")
    stats: dict[str, Any] = {key: _stats(np.concatenate(vals)) for key, vals in all_columns.items()}
    stats[IMAGE_KEY] = _stats(np.concatenate(image_samples), image=True)
    atomic_write_text(root / "meta" / "stats.json", json.dumps(_json_clean(stats), indent=2) + "\n")
    info = {
        "codebase_version": CODEBASE_VERSION,
        "fps": fps,
        "features": features,
        "total_episodes": len(ids),
        "total_frames": total,
        "total_tasks": len(tasks),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH,
        "robot_type": robot_type,
        "splits": {"train": f"0:{len(ids)}"},
        "letac": {"source_metadata": _json_clean(ds.metadata), "code_version": code_version()},
    }
    atomic_write_text(root / "meta" / "info.json", json.dumps(info, indent=4) + "\n")
    return info


def _read_parquet_rows(paths: Sequence[Path]) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    rows: list[dict[str, Any]] = []
    for p in paths:
        rows.extend(pq.read_table(str(p)).to_pylist())
    return rows


def _decoded_frames(path: Path) -> Iterator[NDArray[np.uint8]]:
    """The RGB frames of an MP4, in order (imageio-ffmpeg)."""
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path), pix_fmt="rgb24")
    meta = next(gen)
    w, h = (int(x) for x in meta["size"])
    for raw in gen:
        yield np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 3)


def _float_or_nan(x: Any) -> float:
    return math.nan if x is None else float(x)


def import_lerobot(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    force: bool = False,
    on_trial: Callable[[int, int], None] | None = None,
) -> int:
    """Read a LeRobot dataset written by :func:`export_lerobot` into a new letac store ``dst``;
    returns the number of trials. Frames come back through the video codec (within its error);
    every number and label comes back exactly."""
    import pyarrow.parquet as pq

    root = Path(src)
    if not is_lerobot_dataset(root):
        raise DataError(f"{root}: not a LeRobot dataset (no meta/info.json with a codebase_version)")
    info = json.loads((root / "meta" / "info.json").read_text())
    version = str(info.get("codebase_version"))
    if not version.startswith("v3."):
        raise DataError(f"{root}: LeRobot format {version}; this letac reads v3.x (convert it with lerobot)")
    features: dict[str, Any] = info.get("features", {})
    needed = (IMAGE_KEY, "observation.state", "label.p_slip_mm", *_STRING_FEATURES)
    missing = [k for k in needed if k not in features]
    if missing:
        raise DataError(
            f"{root}: no feature {missing[0]!r}; import reads LeRobot datasets written by "
            "`letac dataset export --format lerobot`"
        )
    fps = int(info["fps"])
    episodes = sorted(
        _read_parquet_rows(sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))),
        key=lambda r: int(r["episode_index"]),
    )
    truth_names = [k[len("truth.") :] for k in features if k.startswith("truth.")]
    meta = {
        "source": "lerobot-import",
        "config": {"source_folder": str(root.resolve()), "codebase_version": version, "fps": fps},
        "code_version": code_version(),
        "source_metadata": (info.get("letac") or {}).get("source_metadata"),
    }
    writer = DatasetWriter(dst, meta, force=force)
    data_cache: dict[str, Any] = {}
    frame_iters: dict[str, tuple[Iterator[NDArray[np.uint8]], list[int]]] = {}
    for done, ep in enumerate(episodes, start=1):
        dpath = root / info["data_path"].format(
            chunk_index=int(ep["data/chunk_index"]), file_index=int(ep["data/file_index"])
        )
        key = str(dpath)
        if key not in data_cache:
            data_cache.clear()
            data_cache[key] = pq.read_table(key)
        table = data_cache[key]
        col_index = table.column("index").to_numpy()
        rows = np.flatnonzero(
            (col_index >= int(ep["dataset_from_index"])) & (col_index < int(ep["dataset_to_index"]))
        )
        part = table.take(rows)
        n = int(ep["length"])
        if part.num_rows != n:
            raise DataError(f"{dpath}: episode {ep['episode_index']} has {part.num_rows} rows, meta says {n}")
        vpath = root / info["video_path"].format(
            video_key=IMAGE_KEY,
            chunk_index=int(ep[f"videos/{IMAGE_KEY}/chunk_index"]),
            file_index=int(ep[f"videos/{IMAGE_KEY}/file_index"]),
        )
        first = round(float(ep[f"videos/{IMAGE_KEY}/from_timestamp"]) * fps)
        vkey = str(vpath)
        if vkey not in frame_iters:
            frame_iters[vkey] = (_decoded_frames(vpath), [0])
        it, pos = frame_iters[vkey]
        if pos[0] > first:
            raise DataError(f"{vpath}: episodes out of order in the video; re-export the dataset")
        frames: list[NDArray[np.uint8]] = []
        try:
            while pos[0] < first:
                next(it)
                pos[0] += 1
            for _ in range(n):
                frames.append(next(it))
                pos[0] += 1
        except StopIteration:
            raise DataError(f"{vpath}: ends before episode {ep['episode_index']}'s last frame") from None
        state = np.asarray(part.column("observation.state").to_pylist(), dtype=np.float64).reshape(n, -1)

        def col(name: str, part: Any = part) -> NDArray[np.float64]:
            return np.array([_float_or_nan(x) for x in part.column(name).to_pylist()], dtype=np.float64)

        def text(name: str, part: Any = part) -> str:
            return str(part.column(name)[0].as_py())

        extra_json = ep.get("letac/extra_json")
        kind = text("trial.label_kind")
        if kind not in _LABEL_KINDS:
            raise DataError(
                f"{dpath}: label kind {kind!r} unknown; expected one of {', '.join(_LABEL_KINDS)}"
            )
        writer.write(
            TrialData(
                trial_id=str(ep.get("letac/trial_id") or text("trial.trial_id")),
                material=text("trial.material"),
                object_name=text("trial.object_name"),
                label_kind=kind,  # type: ignore[arg-type]  # checked against _LABEL_KINDS above
                frames=np.stack(frames),
                width_mm=state[:, 0].copy(),
                velocity_mm_s=state[:, 1].copy(),
                label_mm=col("label.p_slip_mm"),
                load_n=col("observation.load_n"),
                in_contact=np.asarray(part.column("observation.in_contact").to_pylist(), dtype=bool),
                time_s=col("letac.time_s"),
                load_r_mm=float(col("trial.load_r_mm")[0]),
                p_slip_mm=float(col("trial.p_slip_mm")[0]),
                truth={name: col(f"truth.{name}") for name in ep.get("letac/truth_columns", truth_names)},
                extra=json.loads(extra_json) if extra_json else {},
                reference=_read_reference(root / ref) if (ref := ep.get("letac/reference_png")) else None,
            )
        )
        if on_trial is not None:
            on_trial(done, len(episodes))
    writer.finish()  # complete: the store is no longer marked partial
    return len(episodes)
