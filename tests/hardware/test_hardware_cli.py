"""``letac sim wsg50-server`` as a real child process driven over TCP, and ``letac bench wsg50``."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from letac.hardware.wsg50 import protocol as wp
from letac.hardware.wsg50.client import WSG50


def letac_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "letac.cli.main", *args]


@pytest.mark.timeout(60)
def test_server_command_serves_a_grasp() -> None:
    proc = subprocess.Popen(
        letac_cmd("sim", "wsg50-server", "--port", "0", "--object-width-mm", "30", "--duration-s", "30"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert "listening on 127.0.0.1:" in line, line
        port = int(line.rsplit(":", 1)[1])
        with WSG50("127.0.0.1", port, timeout_s=3.0) as gripper:
            gripper.set_force_limit(15.0)
            assert gripper.grasp(35.0, 200.0) is wp.Status.SUCCESS
            assert gripper.read_width() == pytest.approx(30.0 - 15.0 / 5.0, abs=0.1)  # default 5 N/mm
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_server_command_refuses_a_bad_object() -> None:
    out = subprocess.run(
        letac_cmd("sim", "wsg50-server", "--port", "0", "--object-width-mm", "-3"),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert "width_mm" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.timeout(120)
def test_bench_prints_one_json_object() -> None:
    out = subprocess.run(
        letac_cmd("bench", "wsg50", "--json", "--goals", "50", "--stream-s", "0.3", "--in-process"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    for key in ("roundtrip_ms_p50", "roundtrip_ms_p99", "stream_rate_hz", "stream_max_rate_hz"):
        assert result[key] > 0
    assert result["roundtrip_ms_p99"] >= result["roundtrip_ms_p50"]
    assert result["stream_errors"] == 0


@pytest.mark.timeout(120)
def test_letac_run_end_to_end_with_the_simulated_server_and_a_video(tmp_path) -> None:
    """`letac run --gripper wsg50://... --sensor video:...` closes the simulated fingers over TCP."""
    import cv2
    import numpy as np

    from letac.hardware.wsg50.sim_server import (
        SpringObject,
        WSG50ServerConfig,
        WSG50SimDevice,
        WSG50SimServer,
    )

    video = tmp_path / "tactile.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (400, 300))
    base = np.random.default_rng(0).integers(60, 120, (300, 400, 3), dtype=np.uint8)
    for _ in range(30):
        writer.write(base)
    writer.release()
    with WSG50SimServer(WSG50SimDevice(WSG50ServerConfig(port=0), SpringObject(30.0, 5.0))) as server:
        host, port = server.address
        out = subprocess.run(
            letac_cmd(
                "run",
                "--controller",
                "pd",
                "--gripper",
                f"wsg50://{host}:{port}?timeout=2",
                "--sensor",
                f"video:{video}?loop=1",
                "--duration",
                "1.5",
            ),
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert out.returncode == 0, out.stderr
        snap = server.snapshot()
    assert snap.script_goals > 10  # goals streamed through script mode
    assert snap.width_mm < 110.0 - 1.0  # the PD baseline closes at 2.5 mm/s before contact
    assert not snap.fast_stop  # the run closed the connection with an announcement
