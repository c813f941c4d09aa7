"""The simulated WSG 50's device driven directly: bytes in, replies out, a hand-moved clock, no
socket and no thread (the TCP server is only its transport)."""

from __future__ import annotations

from letac.hardware.wsg50 import protocol as wp
from letac.hardware.wsg50.sim_device import Fault, FaultKind, SpringObject, WSG50SimDevice


class _Clock:
    """Seconds that move only when told."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _replies(device: WSG50SimDevice, session: object) -> list[wp.Reply]:
    decoder = wp.FrameDecoder()
    return [wp.decode_reply(f) for f in decoder.feed(device.take_output(session))]  # type: ignore[arg-type]


def _run(device: WSG50SimDevice, clock: _Clock, seconds: float, dt: float = 0.005) -> None:
    for _ in range(round(seconds / dt)):
        clock.t += dt
        device.step()


def test_a_move_answers_pending_then_success_when_the_fingers_arrive() -> None:
    clock = _Clock()
    device = WSG50SimDevice(clock=clock)
    link = device.open_session()
    device.receive(link, wp.encode_move(60.0, 100.0))
    device.step()
    assert [(r.command_id, r.status) for r in _replies(device, link)] == [
        (wp.Command.MOVE, wp.Status.CMD_PENDING)
    ]
    _run(device, clock, 0.2)
    assert _replies(device, link) == []  # 50 mm at 100 mm/s takes ~0.5 s
    _run(device, clock, 1.0)
    assert [(r.command_id, r.status) for r in _replies(device, link)] == [
        (wp.Command.MOVE, wp.Status.SUCCESS)
    ]
    assert abs(device.snapshot().width_mm - 60.0) <= device.config.position_tolerance_mm


def test_a_grasp_on_a_part_holds_and_a_bare_hang_up_is_a_fast_stop() -> None:
    clock = _Clock()
    device = WSG50SimDevice(obj=SpringObject(width_mm=40.0, stiffness_n_per_mm=20.0), clock=clock)
    link = device.open_session()
    device.receive(link, wp.encode_grasp(45.0, 50.0))
    _run(device, clock, 2.0)
    statuses = [r.status for r in _replies(device, link)]
    assert statuses == [wp.Status.CMD_PENDING, wp.Status.SUCCESS]
    snap = device.snapshot()
    assert snap.grasping_state is wp.GraspingState.HOLDING and snap.width_mm < 40.0 and snap.force_n > 0.0
    device.close_session(link, bare=True)
    assert device.snapshot().fast_stop is False  # published at the next step
    device.step()
    assert device.snapshot().fast_stop and device.snapshot().bare_disconnects == 1


def test_faults_corrupt_crc_and_drop_the_link_without_a_socket() -> None:
    clock = _Clock()
    device = WSG50SimDevice(clock=clock)
    link = device.open_session()
    device.inject(Fault(FaultKind.CORRUPT_CRC, command_id=wp.Command.GET_WIDTH))
    device.receive(link, wp.encode_get(wp.Command.GET_WIDTH))
    device.step()
    decoder = wp.FrameDecoder()
    assert decoder.feed(device.take_output(link)) == []
    assert len(decoder.pop_rejected()) == 1  # the answer's CRC is broken
    # a corrupted request is answered CHECKSUM_ERROR
    bad = bytearray(wp.encode_get(wp.Command.GET_WIDTH))
    bad[-1] ^= 0xFF
    device.receive(link, bytes(bad))
    device.step()
    assert [r.status for r in _replies(device, link)] == [wp.Status.CHECKSUM_ERROR]
    device.inject(Fault(FaultKind.DROP_CONNECTION))
    device.receive(link, wp.encode_get(wp.Command.GET_SPEED))
    assert link.closed  # the transport hangs up on seeing this
    device.step()
    assert device.snapshot().connections_open == 0 and device.snapshot().fast_stop


def test_a_delayed_answer_keeps_the_stream_order() -> None:
    clock = _Clock()
    device = WSG50SimDevice(clock=clock)
    link = device.open_session()
    device.inject(Fault(FaultKind.DELAY, command_id=wp.Command.GET_WIDTH, delay_s=0.1))
    device.receive(link, wp.encode_get(wp.Command.GET_WIDTH))
    device.receive(link, wp.encode_get(wp.Command.GET_SPEED))
    device.step()
    assert _replies(device, link) == []
    _run(device, clock, 0.12)
    assert [r.command_id for r in _replies(device, link)] == [wp.Command.GET_WIDTH, wp.Command.GET_SPEED]
