"""Collection runs: serial == pool, kill -9 and resume, refusals, configs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from letac.collect.config import CollectionConfig, load_collection_config
from letac.collect.runner import collect_dataset, plan_trials
from letac.config import dump_toml
from letac.datasets import ZarrGraspDataset, open_dataset, split_by_trial
from letac.errors import ConfigError, DataError

TINY = CollectionConfig(
    objects=("rigid_block", "gel_block"),
    trials_per_object=2,
    frame_height_px=48,
    frame_width_px=64,
    store_truth=True,
    image_truth=True,
)


def test_serial_and_pool_write_identical_datasets(tmp_path: Path) -> None:
    serial = collect_dataset(TINY, tmp_path / "serial", workers=1)
    pool = collect_dataset(TINY, tmp_path / "pool", workers=2)
    assert serial.trials_written == pool.trials_written == len(plan_trials(TINY)) == 5
    a = open_dataset(tmp_path / "serial")
    b = open_dataset(tmp_path / "pool")
    assert isinstance(a, ZarrGraspDataset) and isinstance(b, ZarrGraspDataset)
    assert a.trial_digests() == b.trial_digests()
    assert a.fingerprint() == b.fingerprint()
    assert a.image_shape == (48, 64)
    # Ground truth and metadata travel with the data.
    tid = "gel_block-00000"
    truth = a.truth(tid)
    assert {"grip_force_n", "tangential_load_n", "contact_area_px", "marker_signal_px"} <= set(truth)
    assert a.metadata["collection"]["objects"] == ["rigid_block", "gel_block"]
    assert a.metadata["code_version"]
    attrs = a.trial_attrs(tid)
    assert attrs["extra"]["slip_onset_width_mm"] is None or attrs["label_kind"] in ("measured", "no_slip")
    train, val = split_by_trial(a, 0.4, seed=1)
    assert not ({a.records[i].trial_id for i in train} & {a.records[i].trial_id for i in val})


def test_resume_appends_and_more_trials_extend(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    collect_dataset(TINY, out, workers=1)
    again = collect_dataset(TINY, out, workers=1, resume=True)
    assert again.trials_written == 0 and again.trials_skipped == 5
    import dataclasses

    bigger = dataclasses.replace(TINY, trials_per_object=3)
    more = collect_dataset(bigger, out, workers=1, resume=True)
    assert more.trials_written == 2 + 0 and more.trials_skipped == 5  # 1 extra per object, empty stays 1
    reference = collect_dataset(bigger, tmp_path / "ref", workers=1)
    assert reference.trials_written == 7
    assert open_dataset(out).fingerprint() == open_dataset(tmp_path / "ref").fingerprint()
    with pytest.raises(DataError, match="another config"):
        collect_dataset(dataclasses.replace(TINY, seed=5), out, resume=True)
    with pytest.raises(DataError, match="--force"):
        collect_dataset(TINY, out)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    with pytest.raises(DataError, match="not a letac dataset"):
        collect_dataset(TINY, foreign, force=True)
    assert (foreign / "notes.txt").read_text() == "keep"


def test_unknown_object_and_bad_config(tmp_path: Path) -> None:
    import dataclasses

    with pytest.raises(ConfigError, match="unknown object 'teapot'"):
        collect_dataset(dataclasses.replace(TINY, objects=("teapot",)), tmp_path / "x")
    assert not (tmp_path / "x").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text("trials_per_object = 2\n[protocol]\nopen_speed = 3.0\n")
    with pytest.raises(ConfigError, match="open_speed"):
        load_collection_config(bad)
    good = tmp_path / "good.toml"
    good.write_text(dump_toml(TINY))
    assert load_collection_config(good) == TINY


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "letac.cli.main", *args]


def test_kill_minus_nine_then_resume_loses_at_most_the_trial_in_flight(tmp_path: Path) -> None:
    import dataclasses

    config = dataclasses.replace(
        TINY, objects=("rigid_block", "soft_rubber", "gel_block"), trials_per_object=3
    )
    cfg = tmp_path / "collect.toml"
    cfg.write_text(dump_toml(config))
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        _cli(
            "collect",
            "--config",
            str(cfg),
            "--out",
            str(out),
            "--workers",
            "1",
            "--quiet",
            "--trials",
            "3",
            "--seed",
            "0",
        ),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    trials_dir = out / "trials"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if trials_dir.is_dir() and sum(1 for p in trials_dir.iterdir() if p.is_dir()) >= 3:
            break
        if proc.poll() is not None:
            pytest.fail(
                f"collect ended before it could be killed: {proc.stderr.read() if proc.stderr else ''}"
            )
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    written = {p.name for p in trials_dir.iterdir() if p.is_dir()}
    staged = list((out / ".staging").iterdir()) if (out / ".staging").exists() else []
    assert len(staged) <= 1  # at most the trial in flight is lost
    with pytest.raises(DataError, match=r"partial store.*--resume"):
        open_dataset(out)  # marked partial: training on it is refused
    partial = open_dataset(out, allow_partial=True)  # every completed trial is readable
    assert len(partial.trial_ids()) == len(written) < len(plan_trials(config))
    done = subprocess.run(
        _cli(
            "collect",
            "--config",
            str(cfg),
            "--out",
            str(out),
            "--workers",
            "1",
            "--quiet",
            "--resume",
            "--trials",
            "3",
            "--seed",
            "0",
        ),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "already there" in done.stdout
    reference = tmp_path / "reference"
    collect_dataset(config, reference, workers=1)
    resumed = open_dataset(out)
    assert isinstance(resumed, ZarrGraspDataset)
    ref = open_dataset(reference)
    assert isinstance(ref, ZarrGraspDataset)
    assert resumed.trial_digests() == ref.trial_digests()
    assert resumed.fingerprint() == ref.fingerprint()


def test_ctrl_c_on_a_pool_stops_at_once_and_says_how_to_resume(tmp_path: Path, ctrl_c_when) -> None:
    import dataclasses

    config = dataclasses.replace(
        TINY, objects=("rigid_block", "soft_rubber", "gel_block"), trials_per_object=4
    )
    cfg = tmp_path / "collect.toml"
    cfg.write_text(dump_toml(config))
    out = tmp_path / "stopped"
    trials_dir = out / "trials"
    code, err, took = ctrl_c_when(
        ["collect", "--config", str(cfg), "--out", str(out), "--workers", "2", "--quiet"],
        lambda: trials_dir.is_dir() and any(p.is_dir() for p in trials_dir.iterdir()),
        wait_s=120,
    )
    assert took < 5.0
    assert code == 130, err
    n_planned = len(plan_trials(config))
    n_stored = sum(1 for p in trials_dir.iterdir() if p.is_dir())
    expected = (
        f"letac: interrupted: {n_stored} of {n_planned} trials are in {out}; "
        "rerun the same command with --resume to go on"
    )
    assert err.strip().splitlines() == [expected]


def test_negative_workers_are_refused(tmp_path: Path) -> None:
    with pytest.raises(
        ConfigError, match=r"--workers must be 0 \(one per CPU\), 1 \(serial\) or more, got -1$"
    ):
        collect_dataset(TINY, tmp_path / "ds", workers=-1)
    assert not (tmp_path / "ds").exists()


def test_cli_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from letac.cli.main import main

    existing = tmp_path / "ds"
    collect_dataset(TINY, existing, workers=1)
    for args in (
        ("collect", "--out", str(existing), "--trials", "1"),
        ("collect", "--out", str(tmp_path / "n"), "--objects", "teapot"),
        ("collect", "--out", str(tmp_path / "r"), "--ray-address", "auto", "--trials", "1"),
        ("collect", "--out", str(tmp_path / "f"), "--force", "--resume"),
        ("dataset", "info", str(tmp_path / "missing")),
        ("dataset", "info", str(tmp_path)),
        ("dataset", "plot", str(existing), "--out", str(existing / "zarr.json")),
        ("dataset", "import-letac", str(tmp_path / "missing"), str(tmp_path / "imp")),
    ):
        with pytest.raises(SystemExit) as exc:
            main(list(args))
        assert exc.value.code == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("letac: error:"), (args, err)
    assert not (tmp_path / "r").exists()  # refused before anything was written
    assert not (tmp_path / "n").exists()


def test_cli_info_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from letac.cli.main import main

    out = tmp_path / "ds"
    collect_dataset(TINY, out, workers=1)
    with pytest.raises(SystemExit) as exc:
        main(["dataset", "info", str(out), "--json"])
    assert exc.value.code in (0, None)
    info = json.loads(capsys.readouterr().out)
    assert info["trials"] == 5 and info["image_shape"] == [48, 64, 3]
    assert set(info["materials"]) == {"rigid_block", "gel_block", "empty"}
    png = tmp_path / "fig6.png"
    with pytest.raises(SystemExit):
        main(["dataset", "plot", str(out), "--out", str(png)])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_objects_file_adds_procedural_objects_to_the_blocks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from letac.cli.main import main
    from letac.collect.cli_support import build_collection_config
    from letac.physics.objects import TRAINING_BLOCKS

    objects = tmp_path / "objects.toml"
    with pytest.raises(SystemExit) as done:
        main(["sim", "objects", "--procedural", "3", "--seed", "2", "--out", str(objects)])
    assert done.value.code == 0
    assert "wrote 3 procedural objects" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:  # never overwritten without --force
        main(["sim", "objects", "--procedural", "3", "--out", str(objects)])
    assert exc.value.code == 2
    assert "--force" in capsys.readouterr().err
    config = build_collection_config(None, "", 1, 0, objects)
    assert config.objects == (*TRAINING_BLOCKS, "proc_000", "proc_001", "proc_002")
    assert config.objects_file == str(objects.resolve())
    only = build_collection_config(None, "proc_001,rigid_block", 1, 0, objects)
    assert only.objects == ("proc_001", "rigid_block")
    small = replace(only, frame_height_px=48, frame_width_px=64)
    report = collect_dataset(small, tmp_path / "ds", workers=1)
    ds = ZarrGraspDataset(tmp_path / "ds")
    assert report.trials_written == len(ds.trial_ids())
    materials = {ds.trial_attrs(t).get("material") for t in ds.trial_ids()}
    assert {"proc_001", "rigid_block"} <= materials


def test_visible_contact_flags_only_narrow_the_physical_ones() -> None:
    from letac.collect.config import ProtocolConfig, SensorRandomisation
    from letac.collect.runner import TrialSpec, sensor_config, simulate_trial
    from letac.tactile.render import RenderConfig

    base = replace(TINY, objects=("rigid_block", "soft_rubber"), trials_per_object=1)
    seen = replace(base, protocol=replace(base.protocol, visible_contact_dn=4.0))
    for name in base.objects:
        plain = simulate_trial(TrialSpec(name, 0), base)
        vis = simulate_trial(TrialSpec(name, 0), seen)
        assert np.array_equal(plain.frames, vis.frames) and np.array_equal(plain.label_mm, vis.label_mm)
        assert not np.any(vis.in_contact & ~plain.in_contact)  # never more contact than physics
        assert vis.in_contact.sum() > 0.5 * plain.in_contact.sum()  # presses of a block do show
    with pytest.raises(ConfigError, match="visible_contact_dn"):
        ProtocolConfig(visible_contact_dn=-1.0)
    nominal = replace(base, sensor=SensorRandomisation(include_nominal=True))
    nominal_0, default = sensor_config(nominal, 0), RenderConfig()
    for field in (
        "light_gain",
        "light_rotation_deg",
        "background_gain",
        "background_rgb",
        "noise_std",
        "noise_seed",
        "marker_seed",
        "marker_offset_px",
    ):
        assert getattr(nominal_0, field) == getattr(default, field), field
    assert (nominal_0.height_px, nominal_0.width_px) == (48, 64)
    assert sensor_config(nominal, 1) != sensor_config(nominal, 0)
    assert sensor_config(base, 0) != sensor_config(nominal, 0)
