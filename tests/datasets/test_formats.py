"""Readers and writer on small synthetic data: labelling rules, atomic trials, refusals."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from letac.datasets import (
    AuthorsDataset,
    AuthorsLabelOptions,
    DatasetWriter,
    StoreLabelOptions,
    TrialData,
    ZarrGraspDataset,
    open_dataset,
    split_by_trial,
)
from letac.errors import DataError, InputError


def make_authors_folder(root: Path, rng: np.random.Generator) -> dict[str, dict[int, float]]:
    """A tiny folder in the authors' layout: 2 objects + empty, labels with one above the cut."""
    labels = {"gel": {10: 9.0, 11: 10.0, 15: 12.0}, "soft_rubber_1": {20: 17.0, 21: 16.5}}
    offsets = {
        10: (1.0, 2.0),
        11: (5.0, -6.0),
        15: (0.0, 3.0),
        16: (4.0, 4.0),
        20: (2.0, 0.0),
        21: (8.0, 1.0),
        25: (3.0, 3.0),
    }
    layout = {"gel": [10, 11, 15, 16], "soft_rubber_1": [20, 21, 25], "empty": [30, 31]}
    for obj, trials in layout.items():
        for t in trials:
            x, y = offsets.get(t, (0, 0))
            name = "gel" if obj == "gel" else ("soft_black" if obj != "empty" else "empty")
            for stage in (1, 2) if obj != "empty" else (1,):
                w0 = 30 if obj == "empty" else 10.0 + stage
                d = root / obj / f"tr_{t}_dp_{stage}_{name}_x_{x}_y_{y}_gp_{w0}"
                d.mkdir(parents=True)
                for k in range(1, 4):
                    img = rng.integers(0, 255, (24, 32, 3), dtype=np.uint8)
                    cv2.imwrite(str(d / f"gp_{w0 + 0.1 * k}_frame{k:06d}.jpg"), img)
        if obj in labels:
            np.save(root / f"{obj}.npy", {str(k): v for k, v in labels[obj].items()}, allow_pickle=True)
    return labels


def test_authors_rules_on_synthetic_folder(tmp_path: Path, rng: np.random.Generator) -> None:
    make_authors_folder(tmp_path, rng)
    ds = open_dataset(tmp_path, seed=1)
    assert isinstance(ds, AuthorsDataset)
    assert ds.dropped == {"gel/tr_15": "label 12.000 mm >= cut-off 11.5 mm"}
    by_trial = {r.trial_id: r for r in ds.records}
    # Pseudo-label of gel/tr_16 from the line through (r, p) of tr_10 and tr_11 (two points: exact).
    r10, r11, r16 = np.hypot(1, 2), np.hypot(5, -6), np.hypot(4, 4)
    expect = 9.0 + (10.0 - 9.0) * (r16 - r10) / (r11 - r10)
    assert by_trial["gel/tr_16"].p_slip_mm == pytest.approx(expect)
    assert by_trial["gel/tr_16"].label_kind == "pseudo"
    assert ds.image_shape == (24, 32)
    frames = [r for r in ds.records if r.trial_id == "gel/tr_10"]
    assert [r.frame_index for r in frames] == list(range(6))
    assert [r.width_mm for r in frames] == pytest.approx([11.1, 11.2, 11.3, 12.1, 12.2, 12.3])
    # Raising the cut-off keeps tr_15.
    loose = AuthorsDataset(tmp_path, AuthorsLabelOptions(low_cutoff_mm=25.0), seed=1)
    assert not loose.dropped


@pytest.mark.parametrize("case", ["missing", "file", "foreign", "bad_name"])
def test_bad_inputs_give_one_line_errors(tmp_path: Path, case: str) -> None:
    target = tmp_path / "x"
    if case == "file":
        target.write_text("hello")
    elif case == "foreign":
        (target / "photos").mkdir(parents=True)
        (target / "photos" / "a.jpg").write_bytes(b"")
    elif case == "bad_name":
        (target / "gel" / "tr_1_dp_1_gel_x_0_y_0_gp_1").mkdir(parents=True)
        (target / "gel" / "notes").mkdir()
    with pytest.raises(DataError) as err:
        open_dataset(target)
    assert "\n" not in str(err.value) and str(target) in str(err.value)


def make_trial(
    i: int, material: str, kind: str, load_n: float, p_slip: float, rng: np.random.Generator
) -> TrialData:
    n = 4 + i % 3
    labels = np.full(n, p_slip if kind == "measured" else np.nan)
    return TrialData(
        trial_id=f"{material}-{i:05d}",
        material=material,
        object_name=material,
        label_kind=kind,  # type: ignore[arg-type]
        frames=rng.integers(0, 255, (n, 12, 16, 3), dtype=np.uint8),
        width_mm=np.linspace(10, 11, n),
        velocity_mm_s=rng.uniform(-1, 1, n),
        label_mm=labels,
        load_n=np.full(n, load_n),
        in_contact=np.ones(n, bool),
        time_s=np.arange(n) / 60.0,
        load_r_mm=load_n * 3.0,
        p_slip_mm=p_slip,
        truth={"normal_force_n": rng.uniform(0, 5, n)},
        extra={"seed": i},
    )


def test_store_roundtrip_and_pseudo_labels(tmp_path: Path, rng: np.random.Generator) -> None:
    out = tmp_path / "ds"
    w = DatasetWriter(out, {"config": {"a": 1}, "code_version": "test"})
    trials = [
        make_trial(0, "gel", "measured", 2.0, 10.0, rng),
        make_trial(1, "gel", "measured", 6.0, 9.0, rng),
        make_trial(2, "gel", "no_slip", 4.0, float("nan"), rng),
        make_trial(3, "rigid", "measured", 1.0, 18.0, rng),
    ]
    for t in trials:
        w.write(t)
    w.finish()
    ds = open_dataset(out)
    assert isinstance(ds, ZarrGraspDataset)
    assert ds.trial_ids() == sorted(t.trial_id for t in trials)
    assert ds.image_shape == (12, 16)
    k = 0
    for t in trials:
        for j in range(t.n_frames):
            assert np.array_equal(ds.image(k), t.frames[j])
            assert ds.records[k].width_mm == t.width_mm[j]
            k += 1
    pseudo = [r for r in ds.records if r.trial_id == "gel-00002"]
    assert {r.label_kind for r in pseudo} == {"pseudo"}
    assert pseudo[0].p_slip_mm == pytest.approx(9.5)  # midway on the line through (2, 10) and (6, 9)
    assert ds.truth("gel-00000")["normal_force_n"] == pytest.approx(trials[0].truth["normal_force_n"])
    assert ds.trial_digests()["gel-00001"] == trials[1].digest()
    dropped = ZarrGraspDataset(out, StoreLabelOptions(pseudo_labels=False))
    assert "gel-00002" not in dropped.trial_ids() and dropped.fingerprint() != ds.fingerprint()
    tr, va = split_by_trial(ds, 0.5, seed=0)
    assert not ({ds.records[i].trial_id for i in tr} & {ds.records[i].trial_id for i in va})


def test_store_refusals_and_resume(tmp_path: Path, rng: np.random.Generator) -> None:
    out = tmp_path / "ds"
    meta = {"config": {"a": 1}}
    w = DatasetWriter(out, meta)
    w.write(make_trial(0, "gel", "measured", 2.0, 10.0, rng))
    with pytest.raises(DataError, match="--force"):
        DatasetWriter(out, meta)
    with pytest.raises(DataError, match="never overwritten"):
        w.write(make_trial(0, "gel", "measured", 2.0, 10.0, rng))
    with pytest.raises(DataError, match="another config"):
        DatasetWriter(out, {"config": {"a": 2}}, resume=True)
    # Debris of a killed writer is ignored by readers and swept on resume.
    (out / ".staging" / "gel-00009.123.abc").mkdir(parents=True)
    with pytest.raises(DataError, match=r"is a partial store \(1 trials.*--resume to finish it"):
        open_dataset(out)  # the writer never finished
    fp = open_dataset(out, allow_partial=True).fingerprint()
    again = DatasetWriter(out, meta, resume=True)
    assert again.completed_trial_ids() == {"gel-00000"}
    assert not (out / ".staging").exists()
    again.finish()
    assert open_dataset(out).fingerprint() == fp
    DatasetWriter(out, meta, resume=True)  # a resume marks the store partial until it finishes
    with pytest.raises(DataError, match="partial store"):
        open_dataset(out)
    fresh = DatasetWriter(out, meta, force=True)
    assert fresh.completed_trial_ids() == set()
    foreign = tmp_path / "photos"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("mine")
    with pytest.raises(DataError, match="not a letac dataset"):
        DatasetWriter(foreign, meta, force=True)
    assert (foreign / "keep.txt").exists()
    with pytest.raises(InputError):
        DatasetWriter(tmp_path / "new", meta, force=True, resume=True)


def test_empty_store_is_an_error(tmp_path: Path) -> None:
    DatasetWriter(tmp_path / "ds", {"config": {}}).finish()
    with pytest.raises(DataError, match="no trials"):
        open_dataset(tmp_path / "ds")


def test_import_roundtrip_equals_authors_reader(tmp_path: Path, rng: np.random.Generator) -> None:
    from letac.datasets.convert import import_authors_dataset

    make_authors_folder(tmp_path / "src", rng)
    src = AuthorsDataset(tmp_path / "src", seed=5)
    n = import_authors_dataset(tmp_path / "src", tmp_path / "dst", seed=5)
    assert n == len(src.trial_ids())
    dst = open_dataset(tmp_path / "dst")
    key = {r.trial_id: i for i, r in enumerate(dst.records) if r.frame_index == 0}
    assert sorted(key) == src.trial_ids()
    order = [i for tid in src.trial_ids() for i, r in enumerate(src.records) if r.trial_id == tid]
    assert [repr(src.records[i]) for i in order] == [repr(r) for r in dst.records]
    for j, i in enumerate(order):
        assert np.array_equal(src.image(i), dst.image(j))
    with pytest.raises(DataError, match="--force"):
        import_authors_dataset(tmp_path / "src", tmp_path / "dst", seed=5)


def test_hand_written_zarr_bytes_equal_zarrs_own(tmp_path: Path, rng: np.random.Generator) -> None:
    """The store writes metadata and chunks itself (speed); they must be what zarr writes."""
    import json

    import zarr
    from zarr.codecs import ZstdCodec

    from letac.datasets.store import _frames_shard_bytes, frames_array_metadata, table_array_metadata

    frames = (rng.integers(0, 40, (5, 12, 16, 3)) + 90).astype(np.uint8)
    table = rng.normal(size=(5, 6))
    g = zarr.open_group(str(tmp_path / "ref"), mode="w")
    a = g.create_array(
        "frames",
        shape=frames.shape,
        dtype="uint8",
        chunks=(1, 12, 16, 3),
        shards=frames.shape,
        compressors=[ZstdCodec(level=1)],
    )
    a[...] = frames
    t = g.create_array("table", shape=table.shape, dtype="float64", chunks=table.shape, compressors=None)
    t[...] = table
    ref_meta = json.loads((tmp_path / "ref" / "frames" / "zarr.json").read_text())
    assert frames_array_metadata(frames.shape) == ref_meta
    assert table_array_metadata(table.shape) == json.loads(
        (tmp_path / "ref" / "table" / "zarr.json").read_text()
    )
    assert (
        _frames_shard_bytes(frames)
        == (tmp_path / "ref" / "frames" / "c" / "0" / "0" / "0" / "0").read_bytes()
    )
    assert table.astype("<f8").tobytes() == (tmp_path / "ref" / "table" / "c" / "0" / "0").read_bytes()
    # ... and zarr reads what letac wrote.
    out = tmp_path / "ds"
    trial = make_trial(0, "gel", "measured", 2.0, 10.0, rng)
    DatasetWriter(out, {"config": {}}).write(trial)
    arr = zarr.open_array(str(out / "trials" / "gel-00000" / "frames"), mode="r")
    assert np.array_equal(arr[...], trial.frames)
    grp = zarr.open_group(str(out / "trials" / "gel-00000"), mode="r")
    assert grp.attrs["digest"] == trial.digest()


def test_reader_fast_path_and_zarr_fallback_agree(tmp_path: Path, rng: np.random.Generator) -> None:
    import shutil

    import zarr

    out = tmp_path / "ds"
    trials = [make_trial(i, "gel", "measured", 2.0 + i, 10.0 - 0.1 * i, rng) for i in range(3)]
    w = DatasetWriter(out, {"config": {}})
    for t in trials:
        w.write(t)
    w.finish()
    # Rewrite one trial's frames and table with zarr's own defaults (other chunking, compression).
    tdir = out / "trials" / "gel-00001"
    for name, arr in (("frames", trials[1].frames), ("per_frame", None)):
        old = zarr.open_array(str(tdir / name), mode="r")[...] if arr is None else arr
        shutil.rmtree(tdir / name)
        z = zarr.create_array(str(tdir / name), shape=old.shape, dtype=old.dtype, chunks=(2, *old.shape[1:]))
        z[...] = old
    ds = open_dataset(out)
    k = 0
    for t in trials:
        for j in range(t.n_frames):
            assert np.array_equal(ds.image(k), t.frames[j])
            assert ds.records[k].width_mm == t.width_mm[j]
            k += 1
    assert np.array_equal(ds.trial_frames("gel-00002"), trials[2].frames)
    # A damaged shard index is reported, not silently misread.
    shard = out / "trials" / "gel-00000" / "frames" / "c" / "0" / "0" / "0" / "0"
    data = bytearray(shard.read_bytes())
    data[-10] ^= 0xFF
    shard.write_bytes(bytes(data))
    with pytest.raises(DataError, match="checksum"):
        open_dataset(out).image(0)


def test_an_interrupted_import_is_marked_refused_by_train_and_resumes(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    import json
    import subprocess
    import sys

    from letac.datasets.convert import import_authors_dataset
    from letac.errors import RunInterrupted

    make_authors_folder(tmp_path / "src", rng)
    dst = tmp_path / "dst"

    def ctrl_c_after_two(done: int, total: int) -> None:
        if done == 2:
            raise KeyboardInterrupt  # what Ctrl-C raises between two trials

    with pytest.raises(RunInterrupted, match=r"^2 of \d+ trials imported into .*rerun the same command"):
        import_authors_dataset(tmp_path / "src", dst, seed=5, on_trial=ctrl_c_after_two)
    with pytest.raises(
        DataError, match=r"partial store \(2 trials.*rerun the same `letac dataset import-letac`"
    ):
        open_dataset(dst)

    def letac(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "letac.cli.main", *args], capture_output=True, text=True, timeout=300
        )

    info = letac("dataset", "info", str(dst), "--json")
    assert info.returncode == 0, info.stderr
    assert json.loads(info.stdout)["complete"] is False and json.loads(info.stdout)["trials"] == 2
    assert "letac: warning:" in info.stderr and "partial store" in info.stderr
    train = letac("train", "--data", str(dst), "--out", str(tmp_path / "run"), "--epochs", "1")
    assert train.returncode == 2
    assert train.stderr.strip().splitlines() == [
        f"letac: error: {dst} is a partial store (2 trials; "
        "the command writing it stopped early); "
        "rerun the same `letac dataset import-letac` command to finish it"
    ]
    assert not (tmp_path / "run").exists()
    shipped = Path(__file__).resolve().parents[2] / "src" / "letac" / "checkpoints" / "letac-sim-blocks.pt"
    offline = letac("eval-offline", "--data", str(dst), "--checkpoint", str(shipped))
    assert offline.returncode == 2 and "is a partial store" in offline.stderr, offline.stderr

    n = import_authors_dataset(tmp_path / "src", dst, seed=5)  # the same call resumes
    import_authors_dataset(tmp_path / "src", tmp_path / "straight", seed=5)
    resumed, straight = open_dataset(dst), open_dataset(tmp_path / "straight")
    assert len(resumed.trial_ids()) == n
    assert resumed.fingerprint() == straight.fingerprint()
    assert json.loads(letac("dataset", "info", str(dst), "--json").stdout)["complete"] is True
