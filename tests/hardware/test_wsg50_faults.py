"""Injected faults: each ends in recovery or in a clear, typed exception within the timeout."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest

from letac.errors import DeviceTimeoutError, ProtocolError
from letac.hardware.wsg50 import protocol as wp
from letac.hardware.wsg50.client import WSG50
from letac.hardware.wsg50.gripper import WSG50Gripper
from letac.hardware.wsg50.sim_server import Fault, FaultKind, WSG50SimServer
from letac.types import WidthCommand


def test_dropped_connection_raises_then_reconnect_recovers(
    client: WSG50, sim_server: WSG50SimServer, wait_for: Callable[..., None]
) -> None:
    sim_server.inject(Fault(FaultKind.DROP_CONNECTION, wp.Command.GET_WIDTH))
    with pytest.raises(wp.WSG50ConnectionError) as err:
        client.read_width()
    assert "reconnect()" in str(err.value)
    assert not client.connected
    with pytest.raises(wp.WSG50ConnectionError):  # fails fast, does not wait for the timeout
        client.read_force()
    wait_for(lambda: sim_server.snapshot().fast_stop, what="FAST STOP after the drop")
    client.reconnect()  # acknowledges the FAST STOP
    assert client.read_width() == pytest.approx(110.0, abs=0.05)
    assert client.move(60.0, 300.0) is wp.Status.SUCCESS


def test_dropped_connection_wakes_a_waiting_motion(client: WSG50, sim_server: WSG50SimServer) -> None:
    client.move(20.0, 5.0, wait=False)  # would take ~18 s
    sim_server.inject(Fault(FaultKind.DROP_CONNECTION, wp.Command.GET_SPEED))
    with pytest.raises(wp.WSG50ConnectionError):
        client.read_speed()
    with pytest.raises(wp.WSG50ConnectionError):
        client.wait_motion(wp.Command.MOVE)


def test_corrupted_crc_on_a_read_is_retried(client: WSG50, sim_server: WSG50SimServer) -> None:
    sim_server.inject(Fault(FaultKind.CORRUPT_CRC, wp.Command.GET_WIDTH))
    assert client.read_width() == pytest.approx(110.0, abs=0.05)
    assert client.crc_errors == 1
    sim_server.inject(Fault(FaultKind.CORRUPT_CRC, wp.Command.SET_FORCE_LIMIT))
    client.set_force_limit(30.0)
    assert client.get_force_limit() == pytest.approx(30.0)
    assert client.crc_errors == 2


def test_corrupted_crc_on_a_goal_is_a_clear_protocol_error(client: WSG50, sim_server: WSG50SimServer) -> None:
    sim_server.inject(Fault(FaultKind.CORRUPT_CRC, wp.Command.SCRIPT_POSITION))
    with pytest.raises(wp.WSG50ProtocolError) as err:
        client.script_goal(50.0, 100.0)  # goals are not re-sent: the stream's next tick does that
    assert isinstance(err.value, ProtocolError)
    assert "bad CRC" in str(err.value)
    assert client.script_goal(50.0, 100.0).width_mm <= 110.0  # the link itself is fine


def test_corrupted_pending_answer_still_ends_with_the_final_one(
    client: WSG50, sim_server: WSG50SimServer
) -> None:
    sim_server.inject(Fault(FaultKind.CORRUPT_CRC, wp.Command.MOVE))
    assert client.move(80.0, 300.0) is wp.Status.SUCCESS
    assert client.read_width() == pytest.approx(80.0, abs=0.05)


def test_short_delay_is_absorbed(client: WSG50, sim_server: WSG50SimServer) -> None:
    sim_server.inject(Fault(FaultKind.DELAY, wp.Command.GET_FORCE_LIMIT, delay_s=0.2))
    assert client.get_force_limit() == pytest.approx(80.0)


def test_long_delay_times_out_and_the_late_answer_is_not_taken_for_the_next(
    client: WSG50, sim_server: WSG50SimServer
) -> None:
    client.move(20.0, 20.0, wait=False)  # width falls by 20 mm/s: answers differ with their time
    client.timeout_s = 0.3
    sim_server.inject(Fault(FaultKind.DELAY, wp.Command.GET_WIDTH, delay_s=0.6))
    width_before = sim_server.snapshot().width_mm
    t0 = time.monotonic()
    with pytest.raises(wp.WSG50TimeoutError) as err:
        client.read_width()
    assert err.value.command == wp.Command.GET_WIDTH
    assert isinstance(err.value, DeviceTimeoutError) and isinstance(err.value, TimeoutError)
    assert "0.30 s" in str(err.value)
    client.timeout_s = 2.0
    width = client.read_width()  # sent before the late answer arrives
    assert time.monotonic() - t0 > 0.6 - 0.05  # its answer was queued behind the delayed one
    assert width < width_before - 3.0  # measured >= 0.3 s later, not the stale answer
    client.stop()


def test_injected_already_running_is_reported_and_the_adapter_recovers(
    client: WSG50, sim_server: WSG50SimServer, wait_for: Callable[..., None]
) -> None:
    sim_server.inject(Fault(FaultKind.ALREADY_RUNNING, wp.Command.MOVE))
    with pytest.raises(wp.WSG50CommandError) as err:
        client.move(50.0, 100.0)
    assert err.value.status is wp.Status.ALREADY_RUNNING
    sim_server.inject(Fault(FaultKind.ALREADY_RUNNING, wp.Command.MOVE))
    adapter = WSG50Gripper(client, mode="move", owns_client=False)
    adapter.command(WidthCommand(55.0, 300.0))  # refused once: stop, then move again
    wait_for(lambda: abs(sim_server.snapshot().width_mm - 55.0) < 0.05, what="goal after the refusal")
    adapter.close()


def test_stream_survives_refusals_and_counts_them(
    client: WSG50, sim_server: WSG50SimServer, wait_for: Callable[..., None]
) -> None:
    sim_server.inject(Fault(FaultKind.ALREADY_RUNNING, wp.Command.SCRIPT_POSITION, count=2))
    client.start_position_stream(rate_hz=100.0, speed_mm_s=300.0)
    for _ in range(3):
        client.set_goal(45.0)
        time.sleep(0.03)
    wait_for(lambda: abs(sim_server.snapshot().width_mm - 45.0) < 0.05, what="goal after refusals")
    stats = client.stop_position_stream()
    assert stats is not None and stats.errors == 2
    assert "ALREADY_RUNNING" in stats.last_error


def test_unreachable_gripper_is_a_connection_error() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nothing listens here once the socket closes
    with pytest.raises(wp.WSG50ConnectionError) as err:
        WSG50("127.0.0.1", port, timeout_s=0.5).connect()
    assert "cannot reach" in str(err.value)


def test_adapter_stops_reporting_state_after_the_link_drops(
    client: WSG50, sim_server: WSG50SimServer, wait_for: Callable[..., None]
) -> None:
    adapter = WSG50Gripper(client, mode="script", rate_hz=100.0, owns_client=False)
    adapter.command(WidthCommand(60.0, 300.0))
    wait_for(lambda: abs(adapter.read_state().width_mm - 60.0) < 0.05, what="goal before the drop")
    sim_server.inject(Fault(FaultKind.DROP_CONNECTION, wp.Command.SCRIPT_READ))
    wait_for(lambda: not client.connected, what="the stream to notice the drop")
    with pytest.raises(wp.WSG50ConnectionError):
        adapter.read_state()  # never a stale state after the link is gone
    with pytest.raises(wp.WSG50ConnectionError):
        adapter.command(WidthCommand(50.0))
    adapter.close()
