"""Loopback benchmark of the WSG 50 client against the simulated gripper (``letac bench wsg50``).

Measures, in one process run side by side:

* ``roundtrip_ms_p50`` / ``roundtrip_ms_p99``: one script-mode position goal (0xB1) sent and its
  23-byte answer received, synchronous, over loopback TCP;
* ``baseline_get_width_ms_p50``: the smallest request/reply (GET_WIDTH) for comparison, and the
  ratio of the two;
* ``stream_rate_hz``: answered goals per second sustained by the script-mode stream thread at
  ``stream_target_hz`` while another thread keeps replacing the goal (the real gripper manages
  about 30 Hz, so the client must not be the bottleneck); ``stream_max_rate_hz`` the same with
  the rate unthrottled.

By default the server runs in a child process (``letac sim wsg50-server``) so it does not share
the client's interpreter lock, as a real gripper would not.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from letac.errors import DeviceError
from letac.hardware.wsg50.client import WSG50

__all__ = ["WSG50BenchConfig", "run_wsg50_bench", "simulated_server_address"]


@dataclass(frozen=True)
class WSG50BenchConfig:
    """Sizes of the benchmark: goals timed one by one, stream duration and target rate."""

    goals: int = 2000
    stream_s: float = 2.0
    stream_target_hz: float = 250.0
    server_in_process: bool = False
    timeout_s: float = 2.0


@contextmanager
def simulated_server_address(in_process: bool) -> Iterator[tuple[str, int]]:
    """Run a simulated WSG 50 (script mode) on an ephemeral loopback port; yield its address."""
    if in_process:
        from letac.hardware.wsg50.sim_server import WSG50ServerConfig, WSG50SimDevice, WSG50SimServer

        with WSG50SimServer(WSG50SimDevice(WSG50ServerConfig(port=0))) as server:
            yield server.address
        return
    cmd = [sys.executable, "-m", "letac.cli.main", "sim", "wsg50-server", "--port", "0"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline() if proc.stdout is not None else ""
        if "listening on" not in line:
            err = proc.stderr.read() if proc.stderr is not None and proc.poll() is not None else ""
            raise DeviceError(
                f"the simulated WSG 50 did not start ({line.strip() or err.strip()}); run it by hand"
            )
        host, port = line.rsplit(" ", 1)[-1].strip().rsplit(":", 1)
        yield host, int(port)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5.0)


def _percentiles_ms(samples_s: list[float]) -> tuple[float, float, float]:
    arr = np.asarray(samples_s) * 1000.0
    return float(np.median(arr)), float(np.percentile(arr, 99)), float(arr.mean())


def _stream(client: WSG50, rate_hz: float, duration_s: float) -> dict[str, float]:
    stop = threading.Event()

    def feed_goals() -> None:
        i = 0
        while not stop.is_set():
            client.set_goal(40.0 + (i % 20), 300.0)
            i += 1
            time.sleep(0.0005)

    client.start_position_stream(rate_hz=rate_hz, speed_mm_s=300.0)
    feeder = threading.Thread(target=feed_goals, daemon=True)
    feeder.start()
    time.sleep(duration_s)
    stop.set()
    feeder.join(timeout=1.0)
    stats = client.stop_position_stream()
    if stats is None:
        raise DeviceError("the position stream did not run")
    return {
        "rate_hz": stats.reply_rate_hz,
        "missed_ticks": float(stats.missed_ticks),
        "errors": float(stats.errors),
        "goals_sent": float(stats.goals_sent),
        "goals_dropped": float(stats.goals_dropped),
    }


def run_wsg50_bench(config: WSG50BenchConfig | None = None) -> dict[str, object]:
    """Run the benchmark and return the JSON-ready result (see the module docstring)."""
    cfg = config if config is not None else WSG50BenchConfig()
    with (
        simulated_server_address(cfg.server_in_process) as (host, port),
        WSG50(host, port, cfg.timeout_s) as client,
    ):
        for _ in range(50):  # warm up both sides
            client.script_goal(50.0, 300.0)
        script_s: list[float] = []
        get_s: list[float] = []
        for i in range(cfg.goals):
            t0 = time.perf_counter()
            client.script_goal(50.0 + (i % 2), 300.0)
            script_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            client.read_width()
            get_s.append(time.perf_counter() - t0)
        p50, p99, mean = _percentiles_ms(script_s)
        g50, g99, _ = _percentiles_ms(get_s)
        target = _stream(client, cfg.stream_target_hz, cfg.stream_s)
        unthrottled = _stream(client, 5000.0, cfg.stream_s)
    return {
        "bench": "wsg50",
        "server": "in-process thread" if cfg.server_in_process else "child process",
        "goals": cfg.goals,
        "roundtrip_ms_p50": round(p50, 4),
        "roundtrip_ms_p99": round(p99, 4),
        "roundtrip_ms_mean": round(mean, 4),
        "baseline_get_width_ms_p50": round(g50, 4),
        "baseline_get_width_ms_p99": round(g99, 4),
        "ratio_script_goal_vs_get_width_p50": round(p50 / g50, 3) if g50 > 0 else None,
        "stream_target_hz": cfg.stream_target_hz,
        "stream_rate_hz": round(target["rate_hz"], 2),
        "stream_missed_ticks": int(target["missed_ticks"]),
        "stream_errors": int(target["errors"]),
        "stream_goals_sent": int(target["goals_sent"]),
        "stream_goals_dropped": int(target["goals_dropped"]),
        "stream_max_rate_hz": round(unthrottled["rate_hz"], 2),
        "stream_seconds": cfg.stream_s,
        "meets_200_hz": bool(target["rate_hz"] >= 200.0),
        "real_gripper_script_rate_hz_reference": 30.0,
        "cpu_count": os.cpu_count(),
    }
