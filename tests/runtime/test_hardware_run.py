"""End to end on the hardware path: the HARDWARE helper's simulated WSG 50 server over TCP and a
recorded video as the sensor, through ``run_hardware_episode`` (the code ``letac run --gripper``
runs). Real time: each episode lasts about a second."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from letac.runtime.hardware_run import HardwareRunSpec, run_hardware_episode


@pytest.fixture(scope="module")
def grasp_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import imageio.v2 as imageio

    from letac.bench.controller import bench_frames

    ref, frames = bench_frames(30)
    path = tmp_path_factory.mktemp("video") / "grasp.mp4"
    with imageio.get_writer(str(path), fps=25, codec="libx264", quality=9, macro_block_size=2) as w:
        for _ in range(3):
            w.append_data(ref.image)  # type: ignore[attr-defined]
        for f in frames:
            w.append_data(f.image)  # type: ignore[attr-defined]
    return path


def _server(width_mm: float = 45.0):
    from letac.hardware.wsg50.sim_server import (
        SpringObject,
        WSG50ServerConfig,
        WSG50SimDevice,
        WSG50SimServer,
    )

    return WSG50SimServer(
        WSG50SimDevice(WSG50ServerConfig(initial_width_mm=width_mm), SpringObject(40.0, 5.0))
    )


def test_open_loop_grasps_the_spring_on_the_simulated_wsg50(grasp_video: Path) -> None:
    with _server(width_mm=41.0) as srv:
        host, port = srv.address
        ep = run_hardware_episode(
            HardwareRunSpec(
                f"wsg50://{host}:{port}", f"video:{grasp_video}?crop=0&loop=1", "open-loop", duration_s=2.2
            )
        )
    force = ep.column("force_n")
    width = ep.column("width_mm")
    assert width[0] == pytest.approx(41.0, abs=0.1)
    assert width[-1] < 40.0  # squeezing the 40 mm spring
    assert force[-1] > 8.0  # stopped just past the 10 N threshold (noisy reading)
    assert np.ptp(width[-15:]) < 0.5  # holding
    assert ep.event_counts.get("frame_stale", 0) == 0  # video time base is not the loop clock's


def test_dry_run_sends_nothing(grasp_video: Path) -> None:
    with _server() as srv:
        host, port = srv.address
        ep = run_hardware_episode(
            HardwareRunSpec(
                f"wsg50://{host}:{port}",
                f"video:{grasp_video}?crop=0&loop=1",
                "pd",
                duration_s=0.6,
                dry_run=True,
            )
        )
    width = ep.column("width_mm")
    assert np.ptp(width) < 0.05  # the gripper never moved
    assert np.max(np.abs(ep.column("sent_width_mm") - 45.0)) > 0.3  # though the controller wanted to move
    assert np.all(ep.column("features_valid")[3:] > 0.5)  # perception ran on the video


def test_letac_run_hardware_form_dry_run(grasp_video: Path, tmp_path: Path) -> None:
    from letac.cli.main import main

    out = tmp_path / "hw"
    with _server() as srv:
        host, port = srv.address
        args = [
            "run",
            "--gripper",
            f"wsg50://{host}:{port}",
            "--sensor",
            f"video:{grasp_video}?crop=0&loop=1",
        ]
        args += ["--controller", "mpc", "--dry-run", "--duration", "0.5", "--out", str(out), "--no-video"]
        with pytest.raises(SystemExit) as exc:
            main(args)
    assert exc.value.code == 0
    assert (out / "ticks.jsonl").is_file() and (out / "plot.png").is_file()
    import json

    summary = json.loads((out / "episode.json").read_text())
    assert summary["dry_run"] is True and summary["sim"] is False and summary["ticks"] > 10
