"""`letac dataset export --format lerobot` / `import --format lerobot` on a small simulated
collection (and a slice of the authors' real data, where ../shared is present): the LeRobot v3.0
layout checked file by file, the frames back within the video codec's error, every number and
label back exactly, and Rerun's independent LeRobot reader (with the viz extra) loading the export.
"""

from __future__ import annotations

import itertools
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from letac.datasets.lerobot_format import IMAGE_KEY, export_lerobot, import_lerobot
from letac.datasets.store import ZarrGraspDataset
from letac.errors import DataError, InputError

#: The codec's error allowed on a round trip (x264 at crf 18, yuv420p): per trial PSNR and mean |error|.
MIN_PSNR_DB = 35.0
MAX_MEAN_ABS = 4.0


@pytest.fixture(scope="module")
def sim_store(tmp_path_factory: pytest.TempPathFactory, run_cli: Callable[[list[str]], int]) -> Path:
    out = tmp_path_factory.mktemp("lerobot") / "sim"
    args = ["collect", "--trials", "2", "--objects", "rigid_block,gel_block", "--workers", "1"]
    assert run_cli([*args, "--quiet", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def exported(sim_store: Path, run_cli: Callable[[list[str]], int]) -> Path:
    dst = sim_store.parent / "sim-lerobot"
    assert run_cli(["dataset", "export", "--format", "lerobot", str(sim_store), str(dst)]) == 0
    return dst


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)


def assert_same_trials(src: Path, back: Path) -> None:
    """Every trial of ``back`` equals ``src``'s: frames within the codec's error, all else exactly."""
    a, b = ZarrGraspDataset(src), ZarrGraspDataset(back)
    assert sorted(a.stored_trial_ids()) == sorted(b.stored_trial_ids())
    for tid in a.stored_trial_ids():
        x, y = a.trial_data(tid), b.trial_data(tid)
        assert x.frames.shape == y.frames.shape
        assert _psnr(x.frames, y.frames) >= MIN_PSNR_DB, tid
        assert np.mean(np.abs(x.frames.astype(int) - y.frames.astype(int))) <= MAX_MEAN_ABS, tid
        for name in ("width_mm", "velocity_mm_s", "label_mm", "load_n", "time_s", "in_contact"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=f"{tid} {name}")
        for name in ("material", "object_name", "label_kind", "extra"):
            assert getattr(x, name) == getattr(y, name), (tid, name)
        for name in ("load_r_mm", "p_slip_mm"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name))
        assert sorted(x.truth) == sorted(y.truth)
        for name, values in x.truth.items():
            np.testing.assert_array_equal(values, y.truth[name])
        # the no-contact reference travels losslessly (a difference-input model subtracts it)
        assert (x.reference is None) == (y.reference is None), tid
        if x.reference is not None:
            np.testing.assert_array_equal(x.reference, y.reference, err_msg=f"{tid} reference")
            np.testing.assert_array_equal(a.reference_image(tid), b.reference_image(tid))
    # the training records (labels, pseudo-labels fitted on read) are the same
    assert [repr(r) for r in a.records] == [repr(r) for r in b.records]


def test_layout_is_lerobot_v3(sim_store: Path, exported: Path) -> None:
    import imageio_ffmpeg

    ds = ZarrGraspDataset(sim_store)
    trials = [ds.trial_data(t) for t in ds.stored_trial_ids()]
    info = json.loads((exported / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0"
    dt = np.median(np.diff(trials[0].time_s))
    assert info["fps"] == round(1.0 / dt)
    assert info["total_episodes"] == len(trials)
    assert info["total_frames"] == sum(t.n_frames for t in trials)
    feats = info["features"]
    assert feats[IMAGE_KEY]["dtype"] == "video" and feats[IMAGE_KEY]["shape"] == [240, 320, 3]
    assert feats["observation.state"]["names"] == ["width_mm", "velocity_mm_s", "force_n"]
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index", "label.p_slip_mm"):
        assert key in feats
    episodes = pq.read_table(exported / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [e["episode_index"] for e in episodes] == list(range(len(trials)))
    assert episodes[0]["dataset_from_index"] == 0
    for e, nxt in itertools.pairwise(episodes):
        assert e["dataset_to_index"] == nxt["dataset_from_index"]
    data_rows = 0
    for e, t in zip(episodes, trials, strict=True):
        assert e["length"] == t.n_frames and e["letac/trial_id"] == t.trial_id
        data = exported / info["data_path"].format(
            chunk_index=e["data/chunk_index"], file_index=e["data/file_index"]
        )
        table = pq.read_table(data)
        rows = table.filter(table.column("episode_index").to_numpy() == e["episode_index"])
        assert rows.num_rows == t.n_frames
        np.testing.assert_array_equal(rows.column("frame_index").to_numpy(), np.arange(t.n_frames))
        np.testing.assert_allclose(
            rows.column("timestamp").to_numpy(), np.arange(t.n_frames) / info["fps"], atol=1e-6
        )
        assert e[f"videos/{IMAGE_KEY}/to_timestamp"] - e[
            f"videos/{IMAGE_KEY}/from_timestamp"
        ] == pytest.approx(t.n_frames / info["fps"])
        data_rows += rows.num_rows
    assert data_rows == info["total_frames"]
    video = exported / info["video_path"].format(video_key=IMAGE_KEY, chunk_index=0, file_index=0)
    n_video, _ = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert n_video == info["total_frames"]
    tasks = pq.read_table(exported / "meta" / "tasks.parquet")
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    assert tasks.num_rows == info["total_tasks"] == len({t.object_name for t in trials})
    stats = json.loads((exported / "meta" / "stats.json").read_text())
    widths = np.concatenate([t.width_mm for t in trials])
    assert stats["observation.state"]["mean"][0] == pytest.approx(float(np.mean(widths)))
    assert stats["observation.state"]["count"] == [info["total_frames"]]
    assert np.array(stats[IMAGE_KEY]["mean"]).shape == (3, 1, 1)


def test_round_trip_gives_the_same_frames_and_labels(
    sim_store: Path, exported: Path, tmp_path: Path, run_cli: Callable[[list[str]], int]
) -> None:
    back = tmp_path / "back"
    assert run_cli(["dataset", "import", "--format", "lerobot", str(exported), str(back)]) == 0
    src = ZarrGraspDataset(sim_store)
    assert all(src.trial_data(t).reference is not None for t in src.stored_trial_ids())  # collected with one
    assert_same_trials(sim_store, back)


def test_episodes_spread_over_several_files_round_trip(sim_store: Path, tmp_path: Path) -> None:
    dst = tmp_path / "split"
    result = export_lerobot(sim_store, dst, frames_per_file=60)
    videos = sorted((dst / "videos" / IMAGE_KEY).glob("chunk-*/file-*.mp4"))
    data = sorted((dst / "data").glob("chunk-*/file-*.parquet"))
    assert len(videos) == len(data) > 1
    assert result.frames == sum(pq.read_table(p).num_rows for p in data)
    import_lerobot(dst, tmp_path / "back")
    assert_same_trials(sim_store, tmp_path / "back")


def test_refusals(
    sim_store: Path, exported: Path, tmp_path: Path, run_cli: Callable[[list[str]], int]
) -> None:
    with pytest.raises(DataError, match="--force"):
        export_lerobot(sim_store, exported)
    with pytest.raises(DataError, match="not a letac store"):
        export_lerobot(exported, tmp_path / "x")
    (tmp_path / "keep.txt").write_text("mine")
    with pytest.raises(DataError, match="never replaced"):
        export_lerobot(sim_store, tmp_path, force=True)
    with pytest.raises(DataError, match="not a LeRobot dataset"):
        export_lerobot(sim_store, sim_store, force=True)  # a letac store is never overwritten
    assert ZarrGraspDataset(sim_store).stored_trial_ids()
    assert (tmp_path / "keep.txt").read_text() == "mine"
    foreign = tmp_path / "foreign"
    shutil.copytree(exported / "meta", foreign / "meta")
    info = json.loads((foreign / "meta" / "info.json").read_text())
    del info["features"]["label.p_slip_mm"]
    (foreign / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(DataError, match=r"label\.p_slip_mm"):
        import_lerobot(foreign, tmp_path / "y")
    with pytest.raises(InputError, match="crf"):
        export_lerobot(sim_store, tmp_path / "z", crf=99)
    assert run_cli(["dataset", "export", "--format", "hdf5", str(sim_store), str(tmp_path / "z")]) == 2
    assert run_cli(["dataset", "import", str(tmp_path / "keep.txt"), str(tmp_path / "z")]) == 2


def test_rerun_lerobot_reader_loads_the_export(exported: Path) -> None:
    """Rerun's own LeRobot reader (an implementation independent of ours) reads every episode."""
    pytest.importorskip(
        "rerun", reason="rerun-sdk not installed: `make extras` (or pip install 'letac[viz]')"
    )
    from rerun.experimental import LeRobotReader

    info = json.loads((exported / "meta" / "info.json").read_text())
    episodes = pq.read_table(exported / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    reader = LeRobotReader(exported)
    assert reader.episodes() == list(range(info["total_episodes"]))
    for e in episodes:
        rows: dict[str, int] = {}
        samples: list[int] = []
        for chunk in reader.stream(e["episode_index"]):
            if chunk.is_static:
                continue
            key = str(chunk.entity_path).lstrip("/")
            rows[key] = rows.get(key, 0) + int(chunk.num_rows)
            batch = chunk.to_record_batch()
            if key == IMAGE_KEY and "VideoStream:sample" in batch.schema.names:
                samples.extend(int(i) for i in batch.column("frame_index").to_pylist())
        assert rows["label.p_slip_mm"] == rows["observation.state"] == e["length"]
        # one video sample per frame, cut out of the shared file without re-encoding
        assert samples == list(range(e["length"]))


@pytest.mark.shared
def test_authors_real_trials_round_trip(
    real_dev_dir: Path, tmp_path: Path, run_cli: Callable[[list[str]], int]
) -> None:
    """A slice of the authors' real frames: import-letac, export (no capture times: --fps), import."""
    src = tmp_path / "authors"
    (src / "gel").mkdir(parents=True)
    for d in sorted((real_dev_dir / "gel").iterdir())[:6]:
        shutil.copytree(d, src / "gel" / d.name)
    shutil.copy(real_dev_dir / "gel.npy", src / "gel.npy")
    store = tmp_path / "store"
    assert run_cli(["dataset", "import-letac", str(src), str(store)]) == 0
    with pytest.raises(InputError, match="--fps"):
        export_lerobot(store, tmp_path / "lr")
    assert run_cli(["dataset", "export", str(store), str(tmp_path / "lr"), "--fps", "10"]) == 0
    assert run_cli(["dataset", "import", str(tmp_path / "lr"), str(tmp_path / "back")]) == 0
    assert_same_trials(store, tmp_path / "back")
