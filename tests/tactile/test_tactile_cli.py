"""``letac tactile inspect``, ``letac tactile calibrate`` and ``letac bench tactile`` end to end."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from letac.cli.main import main
from letac.tactile.depth import DepthCalibration


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = 0
    try:
        main(list(args))
    except SystemExit as exc:  # typer exits 0 on success, main() exits 2 on LetacError
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def _write_sim_frames(renderer: Any, sim: Any, folder: Path, n: int = 3) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    frames = [renderer.reference_frame().image] + [
        renderer.render(p, seq=i + 1).image for i, p in enumerate(sim.rigid_patches(n - 1, seed=4))
    ]
    paths = []
    for i, img in enumerate(frames):
        p = folder / f"frame_{i:02d}.png"
        cv2.imwrite(str(p), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        paths.append(p)
    return paths


def test_inspect_simulated_folder(
    tmp_path: Path, renderer: Any, sim: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    frames = tmp_path / "frames"
    paths = _write_sim_frames(renderer, sim, frames)
    out = tmp_path / "out"
    code, _stdout, stderr = _run(capsys, "tactile", "inspect", str(frames), "--out", str(out))
    assert code == 0, stderr
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) == len(paths)
    picture = cv2.imread(str(pngs[1]))
    assert picture.shape[1] == 3 * 2 * 320  # three panels at twice the frame size
    # a second run refuses to overwrite, with one line naming --force
    code, _, stderr = _run(capsys, "tactile", "inspect", str(frames), "--out", str(out))
    assert code == 2 and "--force" in stderr
    code, _, stderr = _run(capsys, "tactile", "inspect", str(frames), "--out", str(out), "--force")
    assert code == 0, stderr


def test_inspect_real_trial(tmp_path: Path, real_dev_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trial = sorted(p for p in (real_dev_dir / "hard_rubber").iterdir() if p.is_dir())[0]
    reference = sorted(sorted(p for p in (real_dev_dir / "empty").iterdir() if p.is_dir())[0].glob("*.jpg"))[
        0
    ]
    out = tmp_path / "real"
    code, stdout, stderr = _run(
        capsys, "tactile", "inspect", str(trial), "--reference", str(reference), "--out", str(out)
    )
    assert code == 0, stderr
    assert "0 invalid" in stdout
    assert len(list(out.glob("*.png"))) == 10


def test_inspect_refuses_calibration_of_another_size(
    tmp_path: Path, real_dev_dir: Path, calibration: DepthCalibration, capsys: pytest.CaptureFixture[str]
) -> None:
    calib = tmp_path / "sim.npz"
    calibration.save(calib)
    trial = sorted(p for p in (real_dev_dir / "gel").iterdir() if p.is_dir())[0]
    code, _, stderr = _run(
        capsys, "tactile", "inspect", str(trial), "--calibration", str(calib), "--out", str(tmp_path / "o")
    )
    assert code == 2
    assert "recalibrate" in stderr and len(stderr.strip().splitlines()) == 1


def test_inspect_bad_paths(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, stderr = _run(
        capsys, "tactile", "inspect", str(tmp_path / "missing.png"), "--out", str(tmp_path / "o")
    )
    assert code == 2 and "no such file" in stderr
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    code, _, stderr = _run(capsys, "tactile", "inspect", str(bad), "--out", str(tmp_path / "o"))
    assert code == 2 and "cannot read" in stderr


def test_calibrate_sim_writes_a_loadable_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "calib.npz"
    code, _stdout, stderr = _run(capsys, "tactile", "calibrate", "--sim", "--out", str(path))
    assert code == 0, stderr
    calib = DepthCalibration.load(path, expected_shape=(240, 320))
    assert calib.fit_rmse < 0.05
    code, _, stderr = _run(capsys, "tactile", "calibrate", "--sim", "--out", str(path))
    assert code == 2 and "--force" in stderr
    code, _, stderr = _run(capsys, "tactile", "calibrate", "--out", str(tmp_path / "x.npz"))
    assert code == 2 and "--reference" in stderr


def test_calibrate_from_user_frames(
    tmp_path: Path, renderer: Any, sim: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    """The user path: a reference PNG and ball-press PNGs, circles found in the images."""
    ref = tmp_path / "ref.png"
    cv2.imwrite(str(ref), cv2.cvtColor(renderer.reference_frame().image, cv2.COLOR_RGB2BGR))
    args = ["tactile", "calibrate", "--reference", str(ref), "--ball-radius-mm", "4", "--mm-per-px", "0.063"]
    for i, (c, d) in enumerate(sim.calibration_presses[:4]):
        p = tmp_path / f"press{i}.png"
        cv2.imwrite(
            str(p),
            cv2.cvtColor(renderer.render(sim.ball_patch(4.0, d, c), seq=i + 1).image, cv2.COLOR_RGB2BGR),
        )
        args += ["--press", str(p)]
    out = tmp_path / "user.npz"
    code, _, stderr = _run(capsys, *args, "--out", str(out))
    assert code == 0, stderr
    assert DepthCalibration.load(out).n_presses == 4


def test_bench_tactile_prints_one_json_object(capsys: pytest.CaptureFixture[str]) -> None:
    code, stdout, stderr = _run(
        capsys, "bench", "tactile", "--json", "--repeats", "1", "--frames-per-contact", "1", "--no-accuracy"
    )
    assert code == 0, stderr
    result = json.loads(stdout)
    for key in ("features_ms_p50", "features_ms_p99", "features_cpu_ms_p50", "invalid_frames"):
        assert key in result
    assert result["features_ms_p50"] > 0 and np.isfinite(result["features_ms_p99"])
