"""The WSG 50 client against the simulated gripper over loopback TCP.

Expected values come from the physics of the setup, not from the code under test: a grasp on a
spring of free width w0 and stiffness k with force limit F ends at w0 - F / k.
"""

from __future__ import annotations

import itertools
import socket
from collections.abc import Callable

import pytest

from letac.errors import DeviceError
from letac.hardware.wsg50 import protocol as wp
from letac.hardware.wsg50.client import WSG50
from letac.hardware.wsg50.gripper import WSG50Gripper
from letac.hardware.wsg50.sim_server import WSG50ServerConfig, WSG50SimDevice, WSG50SimServer
from letac.interfaces import Gripper
from letac.types import WidthCommand


def test_full_grasp_over_tcp(client: WSG50, sim_server: WSG50SimServer) -> None:
    assert client.home() is wp.Status.SUCCESS
    assert client.read_width() == pytest.approx(110.0, abs=0.05)
    assert wp.StateBits.REFERENCED in client.read_system_state()
    client.set_acceleration(2000.0)
    assert client.get_acceleration() == pytest.approx(2000.0)
    client.set_force_limit(20.0)
    assert client.get_force_limit() == pytest.approx(20.0)

    assert client.grasp(45.0, 100.0) is wp.Status.SUCCESS
    expected_width = 40.0 - 20.0 / 5.0  # spring: F = k (w0 - w) = F_limit
    assert client.read_width() == pytest.approx(expected_width, abs=0.1)
    assert client.read_force() == pytest.approx(20.0, abs=1.5)  # noisy reading, sigma 0.15 N
    assert client.read_grasping_state() is wp.GraspingState.HOLDING
    state = client.read_system_state()
    assert wp.StateBits.FORCE_CONTROL in state and wp.StateBits.FAST_STOP not in state

    assert client.release(80.0, 100.0) is wp.Status.SUCCESS
    assert client.read_width() == pytest.approx(80.0, abs=0.05)
    assert client.read_force() == pytest.approx(0.0, abs=1e-6)
    assert client.read_grasping_state() is wp.GraspingState.IDLE
    info = client.read_system_info()
    assert info.hardware_revision == 2


def test_grasp_without_part_fails_with_status(client: WSG50, sim_server: WSG50SimServer) -> None:
    sim_server.set_object(None)
    with pytest.raises(wp.WSG50CommandError) as err:
        client.grasp(60.0, 200.0)
    assert err.value.status is wp.Status.CMD_FAILED
    assert "CMD_FAILED" in str(err.value)
    assert client.read_grasping_state() is wp.GraspingState.NO_PART


def test_second_motion_is_refused_and_stop_aborts(client: WSG50) -> None:
    assert client.move(100.0, 5.0, wait=False) is wp.Status.CMD_PENDING
    with pytest.raises(wp.WSG50CommandError) as err:
        client.move(90.0, 5.0)
    assert err.value.status is wp.Status.ALREADY_RUNNING
    assert "stop() first" in str(err.value)
    client.stop()
    with pytest.raises(wp.WSG50CommandError) as aborted:
        client.wait_motion(wp.Command.MOVE)
    assert aborted.value.status is wp.Status.CMD_ABORTED
    assert client.move(60.0, 200.0) is wp.Status.SUCCESS
    assert client.read_width() == pytest.approx(60.0, abs=0.05)


def test_range_errors_name_the_status(client: WSG50) -> None:
    with pytest.raises(wp.WSG50CommandError) as err:
        client.move(200.0, 50.0)
    assert err.value.status is wp.Status.RANGE_ERROR
    with pytest.raises(wp.WSG50CommandError):
        client.set_force_limit(100.0)
    with pytest.raises(DeviceError):  # typed errors are letac DeviceErrors
        client.set_acceleration(10.0)


def test_bare_disconnect_means_fast_stop_and_ack_clears_it(
    sim_server: WSG50SimServer, wait_for: Callable[..., None]
) -> None:
    host, port = sim_server.address
    raw = socket.create_connection((host, port), timeout=2.0)
    raw.close()  # no disconnect announcement
    wait_for(lambda: sim_server.snapshot().fast_stop, what="FAST STOP after a bare close")

    gripper = WSG50(host, port, timeout_s=2.0, acknowledge_on_connect=False).connect()
    try:
        assert wp.StateBits.FAST_STOP in gripper.read_system_state()
        with pytest.raises(wp.WSG50CommandError) as err:
            gripper.move(50.0, 100.0)
        assert err.value.status is wp.Status.ACCESS_DENIED
        assert "acknowledge_fault" in str(err.value)
        with pytest.raises(wp.WSG50CommandError):
            gripper.script_goal(50.0, 100.0)
        gripper.acknowledge_fault()
        assert gripper.move(50.0, 200.0) is wp.Status.SUCCESS
    finally:
        gripper.close()
    # close() announced the disconnect, so the gripper is not in FAST STOP now.
    wait_for(lambda: sim_server.snapshot().connections_open == 0, what="the server to see the close")
    assert not sim_server.snapshot().fast_stop
    assert sim_server.snapshot().bare_disconnects == 1


def test_connect_acknowledges_a_left_over_fast_stop(sim_server: WSG50SimServer) -> None:
    host, port = sim_server.address
    first = WSG50(host, port, timeout_s=2.0).connect()
    first.fast_stop()
    assert sim_server.snapshot().fast_stop
    first.close()
    with WSG50(host, port, timeout_s=2.0) as second:  # acknowledges on connect
        assert wp.StateBits.FAST_STOP not in second.read_system_state()
        assert second.move(70.0, 200.0) is wp.Status.SUCCESS


def test_server_answers_checksum_error_and_unknown_commands(sim_server: WSG50SimServer) -> None:
    host, port = sim_server.address
    with socket.create_connection((host, port), timeout=2.0) as raw:
        bad = bytearray(wp.encode_frame(wp.Command.STOP))
        bad[-1] ^= 0x55
        raw.sendall(bytes(bad) + wp.encode_frame(0x99) + wp.encode_frame(wp.Command.MOVE, b"\x00"))
        decoder = wp.FrameDecoder()
        replies: list[wp.Reply] = []
        while len(replies) < 3:
            replies += [wp.decode_reply(f) for f in decoder.feed(raw.recv(256))]
        assert [(r.command_id, r.status) for r in replies] == [
            (wp.Command.STOP, wp.Status.CHECKSUM_ERROR),
            (0x99, wp.Status.CMD_UNKNOWN),
            (wp.Command.MOVE, wp.Status.NOT_ENOUGH_PARAMS),
        ]
        raw.sendall(wp.encode_frame(wp.Command.DISCONNECT))
        (bye,) = [wp.decode_reply(f) for f in decoder.feed(raw.recv(256))]
        assert bye.ok
    assert sim_server.snapshot().checksum_errors == 1


def test_script_mode_absent_answers_cmd_unknown() -> None:
    with (
        WSG50SimServer(WSG50SimDevice(WSG50ServerConfig(script_mode=False))) as server,
        WSG50(*server.address, timeout_s=2.0) as g,
    ):
        with pytest.raises(wp.WSG50CommandError) as err:
            g.script_goal(50.0, 100.0)
        assert err.value.status is wp.Status.CMD_UNKNOWN
        assert wp.StateBits.SCRIPT_RUNNING not in g.read_system_state()


def test_unreferenced_gripper_needs_homing() -> None:
    with (
        WSG50SimServer(WSG50SimDevice(WSG50ServerConfig(referenced=False))) as server,
        WSG50(*server.address, timeout_s=2.0) as g,
    ):
        with pytest.raises(wp.WSG50CommandError) as err:
            g.move(50.0, 100.0)
        assert err.value.status is wp.Status.NOT_INITIALIZED
        assert g.home(1) is wp.Status.SUCCESS
        assert g.move(50.0, 200.0) is wp.Status.SUCCESS


def test_script_goal_reply_carries_state(client: WSG50, wait_for: Callable[..., None]) -> None:
    reply = client.script_goal(60.0, 200.0)
    assert reply.width_mm == pytest.approx(110.0, abs=1.0)  # the answer comes before the motion
    wait_for(lambda: abs(client.script_read().width_mm - 60.0) < 0.05, what="script goal reached")
    assert wp.StateBits.TARGET_POS_REACHED in client.script_read().state_bits


def test_auto_update_interleaves_with_requests(client: WSG50, wait_for: Callable[..., None]) -> None:
    pushes: list[float] = []
    client.start_auto_update(
        wp.Command.GET_WIDTH, period_ms=10, callback=lambda r: pushes.append(wp.decode_f32(r))
    )
    client.move(60.0, 100.0, wait=False)
    # Other requests are answered correctly while width frames stream in with their own id.
    for _ in range(5):
        assert client.get_force_limit() == pytest.approx(80.0)
        assert client.read_speed() <= 0.0
    client.wait_motion(wp.Command.MOVE)
    wait_for(lambda: len(pushes) >= 10 and abs(pushes[-1] - 60.0) < 0.05, what="width pushes")
    assert client.read_width() == pytest.approx(60.0, abs=0.05)  # served from the newest push
    assert all(b <= a + 1e-6 for a, b in itertools.pairwise(pushes))  # closing: monotone
    client.stop_auto_update(wp.Command.GET_WIDTH)
    assert wp.Command.GET_WIDTH not in client._auto


def test_position_stream_latest_goal_wins(
    client: WSG50, sim_server: WSG50SimServer, wait_for: Callable[..., None]
) -> None:
    client.start_position_stream(rate_hz=20.0, speed_mm_s=300.0)
    for i in range(50):  # far faster than 20 Hz: most goals are replaced before they are sent
        client.set_goal(100.0 - i)
    client.set_goal(30.0)
    wait_for(lambda: abs(sim_server.snapshot().width_mm - 30.0) < 0.05, what="last goal reached")
    stats = client.stop_position_stream()
    assert stats is not None
    assert stats.goals_dropped >= 40
    assert stats.goals_sent <= 11
    assert stats.errors == 0
    assert sim_server.snapshot().script_goals == stats.goals_sent


def test_gripper_adapter_script_mode(
    client: WSG50, sim_server: WSG50SimServer, wait_for: Callable[..., None]
) -> None:
    adapter = WSG50Gripper(client, mode="script", rate_hz=50.0, owns_client=False)
    assert isinstance(adapter, Gripper)
    adapter.command(WidthCommand(50.0, 300.0))
    wait_for(lambda: abs(adapter.read_state().width_mm - 50.0) < 0.05, what="adapter goal reached")
    adapter.command(WidthCommand(38.0, 100.0))  # squeezes the 40 mm spring
    wait_for(lambda: abs(adapter.read_state().force_n - 10.0) < 1.0, what="grip force 5 N/mm x 2 mm")
    adapter.stop()
    adapter.close()
    assert client.connected


def test_gripper_adapter_move_mode(
    client: WSG50, sim_server: WSG50SimServer, wait_for: Callable[..., None]
) -> None:
    adapter = WSG50Gripper(client, mode="move", rate_hz=50.0, owns_client=False)
    adapter.command(WidthCommand(90.0, 10.0))
    adapter.command(WidthCommand(70.0, 300.0))  # replaces a running move: stop + move
    wait_for(lambda: abs(adapter.read_state().width_mm - 70.0) < 0.05, what="move-mode goal reached")
    adapter.stop()
    adapter.close()


def test_move_into_the_object_ends_axis_blocked(client: WSG50) -> None:
    client.set_force_limit(10.0)
    with pytest.raises(wp.WSG50CommandError) as err:
        client.move(20.0, 100.0, stop_on_block=True)  # the 40 mm spring is in the way
    assert err.value.status is wp.Status.AXIS_BLOCKED
    assert client.read_width() == pytest.approx(40.0 - 10.0 / 5.0, abs=0.1)
    assert wp.StateBits.BLOCKED_MINUS in client.read_system_state()


def test_the_server_serves_the_device_it_is_given() -> None:
    """The TCP server takes the socket-free device whole (config, object, physics, clock): what a
    client reads over the socket is that device's state."""
    device = WSG50SimDevice(WSG50ServerConfig(initial_width_mm=62.5, seed=4))
    with WSG50SimServer(device) as server, WSG50(*server.address, timeout_s=2.0) as g:
        assert server.device is device and server.config is device.config
        assert g.read_width() == pytest.approx(62.5, abs=0.05)
