"""The MuJoCo scene video (`letac sim episode --scene-video`): frames of the scene where an OpenGL
context can be made, and a clear reason naming what to install where it cannot."""

from __future__ import annotations

import ctypes.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from letac.physics.objects import load_catalogue
from letac.sim.scene_video import GL_HELP, SceneRecorder, SceneVideoUnavailableError
from letac.sim.world import GraspWorld, TrialSetup

CAT = load_catalogue()
#: The letac command in a fresh process (MUJOCO_GL is read when mujoco is first imported).
LETAC = [sys.executable, "-c", "from letac.cli.main import main; main()"]


def test_recorder_captures_the_scene_at_its_rate_or_says_why_not() -> None:
    world = GraspWorld(CAT["tomato"], None, setup=TrialSetup(), hand_over=False)
    try:
        rec = SceneRecorder(world, fps=50.0, height_px=96, width_px=128)
    except SceneVideoUnavailableError as exc:  # no OpenGL here: the message must say what to do
        assert GL_HELP in str(exc) and "MUJOCO_GL" in str(exc)
        return
    for _ in range(100):  # 0.1 s at 1 ms: 5 frames at 50 fps
        world.advance(0.001)
        rec.capture()
    rec.close()
    assert len(rec.frames) == 5
    assert rec.frames[0].shape == (96, 128, 3) and rec.frames[0].dtype == np.uint8
    assert float(np.std(rec.frames[-1])) > 1.0  # a picture, not a blank


def test_without_a_gl_library_the_episode_goes_on_and_says_why(tmp_path: Path) -> None:
    """OSMesa is chosen; where its library is absent the episode still writes its tactile video
    and the summary names the reason, else the scene video is written too."""
    env = {**os.environ, "MUJOCO_GL": "osmesa"}
    out = tmp_path / "ep"
    cmd = [*LETAC, "sim", "episode", "--object", "tomato", "--trajectory", "hold"]
    cmd += ["--duration", "0.3", "--out", str(out), "--scene-video"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "frames.mp4").is_file()
    if ctypes.util.find_library("OSMesa") is None:
        assert "scene video not written" in summary["scene_video"] and GL_HELP in summary["scene_video"]
        assert "scene video not written" in proc.stderr
        assert not (out / "scene.mp4").exists()
    else:
        assert (out / "scene.mp4").is_file()


@pytest.mark.parametrize("gl", ["egl"])
def test_scene_video_is_written_beside_the_tactile_video(tmp_path: Path, gl: str) -> None:
    if ctypes.util.find_library("EGL") is None:
        pytest.skip("no libEGL on this machine (Debian: libegl1, libgl1-mesa-dri)")
    out = tmp_path / "ep"
    cmd = [*LETAC, "sim", "episode", "--object", "tomato", "--trajectory", "hold"]
    cmd += ["--duration", "0.3", "--out", str(out), "--scene-video"]
    proc = subprocess.run(
        cmd, env={**os.environ, "MUJOCO_GL": gl}, capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert (out / "scene.mp4").is_file() and (out / "frames.mp4").is_file()
    import imageio.v2 as imageio

    n = sum(1 for _ in imageio.get_reader(out / "scene.mp4"))
    assert n == pytest.approx(0.3 * 30, abs=2)  # 30 fps of simulated time
