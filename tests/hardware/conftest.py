"""Fixtures for the hardware tests: a simulated WSG 50 on an ephemeral loopback port."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import pytest

from letac.hardware.wsg50.client import WSG50
from letac.hardware.wsg50.sim_server import SpringObject, WSG50ServerConfig, WSG50SimDevice, WSG50SimServer


@pytest.fixture
def sim_server() -> Iterator[WSG50SimServer]:
    """A simulated WSG 50 with a 40 mm, 5 N/mm spring between the fingers (script mode on)."""
    server = WSG50SimServer(
        WSG50SimDevice(WSG50ServerConfig(port=0, seed=1), SpringObject(width_mm=40.0, stiffness_n_per_mm=5.0))
    )
    server.start()
    try:
        yield server
    finally:
        server.close()


@pytest.fixture
def client(sim_server: WSG50SimServer) -> Iterator[WSG50]:
    """A connected client (2 s timeouts: the test machine is shared and slow)."""
    host, port = sim_server.address
    gripper = WSG50(host, port, timeout_s=2.0, motion_timeout_s=10.0)
    gripper.connect()
    try:
        yield gripper
    finally:
        gripper.close()


def _wait_for(predicate: Callable[[], bool], timeout_s: float = 5.0, what: str = "condition") -> None:
    """Poll ``predicate`` until it holds (fails the test after ``timeout_s``)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.005)


WaitFor = Callable[..., None]


@pytest.fixture
def wait_for() -> WaitFor:
    """``wait_for(predicate, timeout_s=5.0, what=...)``: poll until the predicate holds."""
    return _wait_for
