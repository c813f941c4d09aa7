"""Tests of ``letac sim render``, the static grasp scenes and the real-vs-sim picture builder."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from letac.cli.main import main
from letac.errors import DataError
from letac.physics.objects import load_catalogue
from letac.tactile.render.compare import real_vs_sim_picture
from letac.tactile.render.scene import patch_at_force, patch_at_width


def _run(args: list[str]) -> int:
    with pytest.raises(SystemExit) as info:
        main(args)
    code = info.value.code
    return 0 if code is None else int(code)


def test_sim_render_writes_frame_and_truth(tmp_path: Path) -> None:
    out = tmp_path / "egg.png"
    args = [
        "sim",
        "render",
        "--object",
        "egg",
        "--width-mm",
        "43.2",
        "--shear-n",
        "3",
        "--out",
        str(out),
        "--truth",
    ]
    assert _run(args) == 0
    image = cv2.imread(str(out))
    assert image is not None and image.shape == (240, 320, 3)
    truth = np.load(tmp_path / "egg_truth.npz")
    assert truth["contact_mask"].shape == (240, 320) and truth["contact_mask"].any()
    assert float(truth["depth_mm"].max()) > 0.1
    assert float(truth["normal_force_n"]) > 1.0
    # the load points down (+y): the markers in the contact move down
    disp = truth["marker_px"] - truth["marker_ref_px"]
    assert float(np.median(disp[np.abs(disp).max(axis=1) > 0.5][:, 1])) > 0.0
    assert (tmp_path / "egg_truth.png").is_file()
    # refuses to overwrite without --force, then overwrites with it
    assert _run(args) == 2
    assert _run([*args, "--force"]) == 0


def test_sim_render_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        _run(["sim", "render", "--object", "nope", "--width-mm", "5", "--out", str(tmp_path / "x.png")]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.startswith("letac: error: unknown object 'nope'") and "\n" not in err
    assert (
        _run(["sim", "render", "--object", "egg", "--width-mm", "5", "--out", str(tmp_path / "x.jpg")]) == 2
    )


def test_static_grasp_force_grows_with_squeeze_and_no_contact_when_open() -> None:
    egg = load_catalogue()["egg"]
    assert patch_at_width(egg, egg.width_mm + 1.0).patch is None
    forces = [patch_at_width(egg, egg.width_mm - s).normal_force_n for s in (0.2, 0.4, 0.8)]
    assert 0.0 < forces[0] < forces[1] < forces[2]
    grasp = patch_at_force(egg, 10.0, tangential_load_n=1.0, direction_deg=0.0)
    assert grasp.patch is not None and not grasp.gross_slip
    assert grasp.patch.shear_mm[0] > 0.0 and grasp.patch.shear_mm[1] == pytest.approx(0.0, abs=1e-12)
    assert 0.0 < grasp.patch.stick_ratio < 1.0
    slipping = patch_at_force(egg, 10.0, tangential_load_n=100.0)
    assert slipping.gross_slip and slipping.patch is not None and slipping.patch.stick_ratio == 0.0


def test_real_vs_sim_picture(real_dev_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "rvs.png"
    real_vs_sim_picture(real_dev_dir, out)
    picture = cv2.imread(str(out))
    assert picture is not None and picture.shape[0] > 600 and picture.shape[1] > 1600
    with pytest.raises(DataError, match="exists"):
        real_vs_sim_picture(real_dev_dir, out)


def test_sim_render_on_the_shipped_sensor_profile(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--sensor-profile default``: the authors' 224 x 224 frame, and the contact on their domed
    pad (at a grasp's squeeze, a rigid block takes far less force than on the flat synthetic
    pad, whose whole face presses the gel at once); the frame flags conflict."""
    from letac.physics.objects import load_catalogue

    width = load_catalogue()["rigid_block"].width_mm - 0.15  # 0.15 mm of squeeze: about 5 N domed
    base = ["sim", "render", "--object", "rigid_block", "--width-mm", f"{width:.2f}"]
    out = tmp_path / "profiled.png"
    assert _run([*base, "--out", str(out), "--sensor-profile", "default"]) == 0
    assert cv2.imread(str(out)).shape == (224, 224, 3)
    domed = capsys.readouterr().out
    assert _run([*base, "--out", str(tmp_path / "flat.png")]) == 0
    flat = capsys.readouterr().out

    def grip_force(text: str) -> float:
        return float(text.split("grip force ")[1].split(" N")[0])

    assert grip_force(domed) < 0.5 * grip_force(flat)
    assert (
        _run([*base, "--out", str(tmp_path / "x.png"), "--sensor-profile", "default", "--dataset-224"]) == 2
    )
    assert "--sensor-profile" in capsys.readouterr().err
