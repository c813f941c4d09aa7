"""The simulated WSG 50 without a socket: bytes of requests in, bytes of replies out.

The fingers are :class:`letac.physics.gripper.GripperDynamics` stepped at 1 kHz against an
injected clock; an optional :class:`SpringObject` between the fingers pushes back so a grasp can
end on a part. Everything the client meets on a real gripper is here: CMD_PENDING then a final
status for motion commands, ALREADY_RUNNING for a second motion, FAST STOP on a bare
disconnect (cleared by ACKNOWLEDGE FAULT), CHECKSUM_ERROR for corrupted requests, auto-update
pushes, and the script-mode commands 0xB0-0xB2 (when ``script_mode`` is on; otherwise
CMD_UNKNOWN, as on a gripper without the Lua script). :class:`Fault` injects failures.

A transport drives it: :meth:`WSG50SimDevice.open_session` per client link,
:meth:`~WSG50SimDevice.receive` with the bytes that came in, :meth:`~WSG50SimDevice.step` to
advance to the clock, :meth:`~WSG50SimDevice.take_output` for the bytes due out, and
:meth:`~WSG50SimDevice.close_session` when the link goes. :mod:`letac.hardware.wsg50.sim_server`
is that transport on TCP; tests drive the device directly, with a hand-moved clock and no
threads. Behaviour where the vendor manual is silent and we chose: motion commands during FAST
STOP answer ACCESS_DENIED; a GRASP closes at most ``clamp_travel_mm`` beyond its nominal width and
fails with CMD_FAILED (grasping state NO_PART) if it meets nothing; a script speed goal (0xB2)
drives towards the open or closed end at ``|speed|``; a link that goes without DISCONNECT counts
as a bare disconnect (FAST STOP).

Units: mm, mm/s, mm/s^2, N, s.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import ClassVar

from letac.config import require
from letac.errors import DeviceError
from letac.hardware.wsg50.protocol import (
    ACK_FAULT_KEY,
    LIMITS,
    MOTION_COMMANDS,
    Command,
    Frame,
    FrameDecoder,
    GraspingState,
    ScriptReply,
    StateBits,
    Status,
    encode_reply,
    encode_script_reply,
    expected_request_length,
)
from letac.physics.gripper import GripperDynamics, GripperLimits

__all__ = [
    "Fault",
    "FaultKind",
    "ServerSnapshot",
    "Session",
    "SpringObject",
    "WSG50ServerConfig",
    "WSG50SimDevice",
]


@dataclass(frozen=True)
class SpringObject:
    """A linear spring between the fingers: free width ``width_mm``, stiffness in N/mm.

    The reaction is ``stiffness_n_per_mm * (width_mm - w)`` once the fingers are closer than
    ``width_mm``, else 0 (non-increasing in the finger width, as the physics requires).
    """

    width_mm: float
    stiffness_n_per_mm: float = 5.0

    def __post_init__(self) -> None:
        require(
            math.isfinite(self.width_mm) and 0.0 < self.width_mm <= LIMITS.max_width_mm,
            f"object width_mm must be in (0, {LIMITS.max_width_mm}], got {self.width_mm}",
        )
        require(
            math.isfinite(self.stiffness_n_per_mm) and self.stiffness_n_per_mm > 0.0,
            f"object stiffness_n_per_mm must be > 0, got {self.stiffness_n_per_mm}",
        )

    def reaction_force_n(self, finger_width_mm: float) -> float:
        """Force in N the object pushes the fingers apart with at ``finger_width_mm``."""
        squeeze_mm = self.width_mm - finger_width_mm
        return self.stiffness_n_per_mm * squeeze_mm if squeeze_mm > 0.0 else 0.0


@dataclass(frozen=True)
class WSG50ServerConfig:
    """Settings of the simulated gripper.

    ``port`` 0 picks a free ephemeral port (tests); ``host`` is loopback unless you mean to
    expose it. ``referenced`` False makes motion commands other than HOMING answer
    NOT_INITIALIZED until a homing, as on a freshly powered gripper. ``physics_dt_s`` is the
    integration step; ``block_settle_s`` how long the fingers must stall before a motion is
    reported blocked/holding; ``clamp_travel_mm`` how far past its nominal width a grasp closes.
    """

    host: str = "127.0.0.1"
    port: int = 0
    script_mode: bool = True
    referenced: bool = True
    initial_width_mm: float = 110.0
    physics_dt_s: float = 0.001
    block_settle_s: float = 0.02
    clamp_travel_mm: float = 10.0
    position_tolerance_mm: float = 0.02
    seed: int = 0
    force_noise_n: float = 0.15

    def __post_init__(self) -> None:
        require(0 <= self.port <= 65535, f"port must be within 0..65535, got {self.port}")
        require(
            LIMITS.min_width_mm <= self.initial_width_mm <= LIMITS.max_width_mm,
            f"initial_width_mm must be within 0..110, got {self.initial_width_mm}",
        )
        require(
            0.0 < self.physics_dt_s <= 0.01, f"physics_dt_s must be in (0, 0.01], got {self.physics_dt_s}"
        )
        require(self.block_settle_s >= 0.0, "block_settle_s must be >= 0")
        require(self.clamp_travel_mm >= 0.0, "clamp_travel_mm must be >= 0")
        require(self.position_tolerance_mm > 0.0, "position_tolerance_mm must be > 0")
        require(self.force_noise_n >= 0.0, "force_noise_n must be >= 0")


class FaultKind(StrEnum):
    """Failures the server can inject into its answers."""

    DROP_CONNECTION = "drop_connection"  # hang up instead of answering
    CORRUPT_CRC = "corrupt_crc"  # send the immediate answer with a broken CRC
    DELAY = "delay"  # hold the immediate answer (and all later ones) for delay_s
    ALREADY_RUNNING = "already_running"  # refuse a motion/script goal with ALREADY_RUNNING


@dataclass(frozen=True)
class Fault:
    """One injected failure, applied to the next ``count`` requests with ``command_id``.

    ``command_id`` None matches any request (for ALREADY_RUNNING: any motion or script goal).
    """

    kind: FaultKind
    command_id: int | None = None
    count: int = 1
    delay_s: float = 0.0

    def __post_init__(self) -> None:
        require(self.count >= 1, f"fault count must be >= 1, got {self.count}")
        require(math.isfinite(self.delay_s) and self.delay_s >= 0.0, "fault delay_s must be >= 0")

    def matches(self, command_id: int) -> bool:
        """Whether this fault applies to a request with ``command_id``."""
        if self.command_id is not None:
            return command_id == self.command_id
        if self.kind is FaultKind.ALREADY_RUNNING:
            return command_id in MOTION_COMMANDS or command_id == Command.SCRIPT_POSITION
        return True


@dataclass(frozen=True)
class ServerSnapshot:
    """What the simulated gripper looks like from outside, at one instant (for tests and logs)."""

    width_mm: float
    speed_mm_s: float
    force_n: float
    target_width_mm: float
    force_limit_n: float
    fast_stop: bool
    grasping_state: GraspingState
    motion_command: int | None
    connections_open: int
    connections_total: int
    bare_disconnects: int
    requests: int
    checksum_errors: int
    script_goals: int


@dataclass
class _ArmedFault:
    fault: Fault
    remaining: int


@dataclass
class _Motion:
    command_id: int
    connection: Session
    target_mm: float
    stop_on_block: bool = False
    blocked_since_s: float | None = None


@dataclass
class _AutoUpdate:
    period_s: float
    only_on_change: bool
    next_due_s: float
    last_data: bytes | None = None


@dataclass(eq=False)
class Session:
    """One client link as the device sees it (no socket): its request decoder, the replies due
    (``(time_s, bytes)``, in stream order), its auto-updates, whether it announced DISCONNECT,
    and ``closed`` (set by :meth:`WSG50SimDevice.close_session`, or by the device itself when
    an injected DROP_CONNECTION fault asks the transport to hang up)."""

    peer: str
    decoder: FrameDecoder = field(default_factory=lambda: FrameDecoder(max_payload=64))
    outbox: deque[tuple[float, bytes]] = field(default_factory=deque)
    auto_updates: dict[int, _AutoUpdate] = field(default_factory=dict)
    announced: bool = False
    closed: bool = False


class WSG50SimDevice:
    """The simulated WSG 50's logic (physics, motions, faults, replies), socket-free.

    ``obj`` is the part between the fingers; ``dynamics`` replaces the default physics; ``clock``
    (seconds, monotonic) is the time the physics follows (tests pass a hand-moved one).
    :meth:`inject`, :meth:`set_object` and :meth:`snapshot` may be called from other threads.
    """

    def __init__(
        self,
        config: WSG50ServerConfig | None = None,
        obj: SpringObject | None = None,
        *,
        dynamics: GripperDynamics | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        import numpy as np

        self.config = config if config is not None else WSG50ServerConfig()
        cfg = self.config
        if dynamics is None:
            dynamics = GripperDynamics(
                GripperLimits(force_noise_n=cfg.force_noise_n),
                width_mm=cfg.initial_width_mm,
                rng=np.random.default_rng(cfg.seed),
            )
        self._dyn = dynamics
        self._obj = obj
        self._clock = clock
        self._lock = threading.Lock()
        self._faults: list[_ArmedFault] = []
        self._object_updates: deque[SpringObject | None] = deque()
        self._snapshot: ServerSnapshot | None = None
        self._sessions: list[Session] = []
        self._motion: _Motion | None = None
        self._fast_stop = False
        self._referenced = cfg.referenced
        self._grasp_state = GraspingState.IDLE
        self._blocked_latched = False  # the last motion ended blocked; cleared by the next one
        self._accel_mm_s2 = GripperLimits().max_accel_mm_s2
        self._force_limit_n = dynamics.force_limit_n
        self._t0_s = clock()
        self._sim_offset_s = 0.0
        self._stats = {"total": 0, "bare": 0, "requests": 0, "crc": 0, "script": 0}
        self._publish_snapshot()

    # ------------------------------------------------------------------ external controls
    def inject(self, fault: Fault) -> None:
        """Arm a fault for the next matching request(s) (thread-safe)."""
        with self._lock:
            self._faults.append(_ArmedFault(fault, fault.count))

    def clear_faults(self) -> None:
        """Disarm every injected fault (thread-safe)."""
        with self._lock:
            self._faults.clear()

    def set_object(self, obj: SpringObject | None, *, immediately: bool = False) -> None:
        """Put a part between the fingers, or take it away with None (thread-safe): at the next
        :meth:`step`, or now with ``immediately`` (only from the thread that steps the device)."""
        with self._lock:
            self._object_updates.append(obj)
        if immediately:
            self._apply_object_updates()

    def snapshot(self) -> ServerSnapshot:
        """The latest published state (refreshed by every :meth:`step`)."""
        with self._lock:
            snap = self._snapshot
        if snap is None:  # pragma: no cover - published at construction
            raise DeviceError("the simulated WSG 50 has no state yet")
        return snap

    def start_clock(self) -> None:
        """Take the clock's present time as t = 0 (the server calls it when it starts listening)."""
        self._t0_s = self._clock()
        self._publish_snapshot()

    def _now_s(self) -> float:
        return self._clock() - self._t0_s

    # ------------------------------------------------------------------ the transport's calls
    def open_session(self, peer: str = "test") -> Session:
        """A new client link (the server calls this on accept)."""
        session = Session(peer=peer)
        self._sessions.append(session)
        self._stats["total"] += 1
        return session

    def close_session(self, session: Session, *, bare: bool) -> None:
        """The link is gone (``bare``: without a DISCONNECT announcement, which means FAST STOP, as
        on the real gripper; also when the device drops it for an injected fault)."""
        if session.closed:
            return
        session.closed = True
        self._sessions = [s for s in self._sessions if s is not session]
        if self._motion is not None and self._motion.connection is session:
            self._motion = None
            self._dyn.stop()
        if bare and not session.announced:
            self._stats["bare"] += 1
            self._enter_fast_stop()

    def receive(self, session: Session, data: bytes) -> None:
        """Bytes from the client: decode, count, answer (replies go to the session's outbox; a
        corrupted request is answered CHECKSUM_ERROR)."""
        frames = session.decoder.feed(data)
        for rejected in session.decoder.pop_rejected():
            self._stats["crc"] += 1
            self._queue(session, encode_reply(rejected.command_id, Status.CHECKSUM_ERROR))
        for frame in frames:
            if session.closed:
                return
            self._stats["requests"] += 1
            self._handle(session, frame)

    def step(self) -> None:
        """Advance to the clock: object updates, physics, motion completion, auto-updates, and the
        published snapshot (call before taking output: a client that got an answer sees its effect)."""
        self._apply_object_updates()
        self._advance_physics()
        self._check_motion()
        self._push_auto_updates()
        self._publish_snapshot()

    def take_output(self, session: Session) -> bytes:
        """The bytes due to the client by now (delayed replies stay queued, in order)."""
        now = self._now_s()
        out = bytearray()
        while session.outbox and session.outbox[0][0] <= now:
            out += session.outbox.popleft()[1]
        return bytes(out)

    @property
    def busy(self) -> bool:
        """Whether something is due soon (a motion, auto-updates or queued replies): the server then
        polls at 1 ms instead of 10 ms."""
        return self._motion is not None or any(s.auto_updates or s.outbox for s in self._sessions)

    def _advance_physics(self) -> None:
        """Step the physics up to the wall clock (at most 0.2 s of catch-up per call)."""
        dyn = self._dyn
        dt = self.config.physics_dt_s
        lag_s = self._now_s() - self._sim_offset_s - dyn.time_s
        steps = int(lag_s / dt)
        if steps <= 0:
            return
        if steps > 200:  # the host stalled: skip ahead instead of running a burst
            self._sim_offset_s += (steps - 200) * dt
            steps = 200
        reaction = self._obj.reaction_force_n if self._obj is not None else None
        dyn.step(steps * dt, reaction)

    def _apply_object_updates(self) -> None:
        with self._lock:
            while self._object_updates:
                self._obj = self._object_updates.popleft()

    def _publish_snapshot(self) -> None:
        dyn = self._dyn
        snap = ServerSnapshot(
            width_mm=dyn.width_mm,
            speed_mm_s=dyn.speed_mm_s,
            force_n=dyn.true_force_n,
            target_width_mm=dyn.target_width_mm,
            force_limit_n=dyn.force_limit_n,
            fast_stop=self._fast_stop,
            grasping_state=self._grasp_state,
            motion_command=None if self._motion is None else self._motion.command_id,
            connections_open=len(self._sessions),
            connections_total=self._stats["total"],
            bare_disconnects=self._stats["bare"],
            requests=self._stats["requests"],
            checksum_errors=self._stats["crc"],
            script_goals=self._stats["script"],
        )
        with self._lock:
            self._snapshot = snap

    def _queue(self, conn: Session, data: bytes, delay_s: float = 0.0) -> None:
        due = self._now_s() + delay_s
        if conn.outbox:  # keep the order of the byte stream: nothing overtakes a delayed answer
            due = max(due, conn.outbox[-1][0])
        conn.outbox.append((due, data))  # taken by take_output, after the snapshot is published

    # ------------------------------------------------------------------ faults
    def _take_fault(self, command_id: int) -> Fault | None:
        with self._lock:
            for armed in self._faults:
                if armed.fault.matches(command_id):
                    armed.remaining -= 1
                    if armed.remaining <= 0:
                        self._faults.remove(armed)
                    return armed.fault
        return None

    # ------------------------------------------------------------------ state helpers
    def _enter_fast_stop(self) -> None:
        self._fast_stop = True
        self._dyn.stop()
        self._abort_motion()

    def _abort_motion(self) -> None:
        motion = self._motion
        if motion is None:
            return
        self._motion = None
        if not motion.connection.closed:
            self._queue(motion.connection, encode_reply(motion.command_id, Status.CMD_ABORTED))
        if self._grasp_state in (GraspingState.GRIPPING, GraspingState.RELEASING, GraspingState.POSITIONING):
            self._grasp_state = GraspingState.IDLE

    def _state_bits(self) -> StateBits:
        dyn = self._dyn
        bits = StateBits(0)
        if self._referenced:
            bits |= StateBits.REFERENCED
        moving = abs(dyn.speed_mm_s) > 0.05
        if moving:
            bits |= StateBits.MOVING
        else:
            bits |= StateBits.AXIS_STOPPED
        if dyn.blocked or self._blocked_latched:
            bits |= StateBits.BLOCKED_MINUS
        if abs(dyn.target_width_mm - dyn.width_mm) <= self.config.position_tolerance_mm:
            bits |= StateBits.TARGET_POS_REACHED
        if self._grasp_state is GraspingState.HOLDING:
            bits |= StateBits.FORCE_CONTROL
        if self._fast_stop:
            bits |= StateBits.FAST_STOP
        if self.config.script_mode:
            bits |= StateBits.SCRIPT_RUNNING
        return bits

    def _force_reading_n(self) -> float:
        return float(self._dyn.state.force_n) if self._dyn.true_force_n > 0.0 else 0.0

    def _script_reply(self) -> ScriptReply:
        dyn = self._dyn
        force = self._force_reading_n()
        return ScriptReply(
            state_low=int(self._state_bits()) & 0xFF,
            width_mm=dyn.width_mm,
            speed_mm_s=dyn.speed_mm_s,
            motor_force_n=force,
            finger0_force_n=force,
            finger1_force_n=force,
        )

    def _value_data(self, command_id: int) -> bytes:
        dyn = self._dyn
        if command_id == Command.GET_SYSTEM_STATE:
            return struct.pack("<I", int(self._state_bits()))
        if command_id == Command.GET_GRASPING_STATE:
            return bytes([int(self._grasp_state)])
        if command_id == Command.GET_WIDTH:
            return struct.pack("<f", dyn.width_mm)
        if command_id == Command.GET_SPEED:
            return struct.pack("<f", dyn.speed_mm_s)
        return struct.pack("<f", self._force_reading_n())  # GET_FORCE

    # ------------------------------------------------------------------ motion
    def _check_motion(self) -> None:
        motion = self._motion
        if motion is None:
            return
        dyn = self._dyn
        now = self._now_s()
        reached = (
            abs(dyn.width_mm - motion.target_mm) <= self.config.position_tolerance_mm
            and abs(dyn.speed_mm_s) < 0.05
        )
        if dyn.blocked:
            if motion.blocked_since_s is None:
                motion.blocked_since_s = now
        else:
            motion.blocked_since_s = None
        blocked = (
            motion.blocked_since_s is not None and now - motion.blocked_since_s >= self.config.block_settle_s
        )
        status: Status | None = None
        if motion.command_id == Command.GRASP:
            if blocked:
                self._grasp_state = GraspingState.HOLDING
                status = Status.SUCCESS
            elif reached:
                self._grasp_state = GraspingState.NO_PART
                status = Status.CMD_FAILED
        elif blocked:
            status = Status.AXIS_BLOCKED
            self._blocked_latched = True
            if motion.stop_on_block or motion.command_id != Command.MOVE:
                dyn.stop()
            if motion.command_id == Command.RELEASE:
                self._grasp_state = GraspingState.IDLE
        elif reached:
            status = Status.SUCCESS
            if motion.command_id == Command.HOMING:
                self._referenced = True
            if motion.command_id in (Command.RELEASE, Command.MOVE):
                self._grasp_state = GraspingState.IDLE
        if status is not None:
            self._motion = None
            if not motion.connection.closed:
                self._queue(motion.connection, encode_reply(motion.command_id, status))

    def _start_motion(self, conn: Session, command_id: int, target_mm: float, speed_mm_s: float) -> Status:
        """Begin a motion (the caller has validated it); returns the immediate status."""
        self._blocked_latched = False
        self._dyn.set_target(target_mm, speed_mm_s)
        self._motion = _Motion(command_id, conn, target_mm)
        return Status.CMD_PENDING

    # ------------------------------------------------------------------ requests
    def _handle(self, conn: Session, frame: Frame) -> None:
        cid = frame.command_id
        fault = self._take_fault(cid)
        if fault is not None and fault.kind is FaultKind.DROP_CONNECTION:
            self.close_session(conn, bare=True)  # the transport sees ``closed`` and hangs up
            return
        if fault is not None and fault.kind is FaultKind.ALREADY_RUNNING:
            replies = [encode_reply(cid, Status.ALREADY_RUNNING)]
        else:
            replies = self._execute(conn, frame)
        if not replies:
            return
        delay_s = fault.delay_s if fault is not None and fault.kind is FaultKind.DELAY else 0.0
        first = replies[0]
        if fault is not None and fault.kind is FaultKind.CORRUPT_CRC:
            first = first[:-1] + bytes([first[-1] ^ 0xFF])
        self._queue(conn, first, delay_s)
        for more in replies[1:]:
            self._queue(conn, more)

    def _execute(self, conn: Session, frame: Frame) -> list[bytes]:
        cid = frame.command_id
        payload = frame.payload
        try:
            command = Command(cid)
        except ValueError:
            return [encode_reply(cid, Status.CMD_UNKNOWN)]
        if command in (Command.SCRIPT_READ, Command.SCRIPT_POSITION, Command.SCRIPT_SPEED) and not (
            self.config.script_mode
        ):
            return [encode_reply(cid, Status.CMD_UNKNOWN)]
        expected = expected_request_length(cid)
        if expected is not None and len(payload) != expected:
            short = len(payload) < expected
            return [encode_reply(cid, Status.NOT_ENOUGH_PARAMS if short else Status.CMD_FORMAT_ERROR)]
        handler = self._HANDLERS.get(command)
        if handler is None:
            return [encode_reply(cid, Status.CMD_UNKNOWN)]
        return handler(self, conn, command, payload)

    def _h_disconnect(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        conn.announced = True
        conn.auto_updates.clear()
        return [encode_reply(command, Status.SUCCESS)]

    def _motion_refusal(self, command: Command) -> Status | None:
        if self._fast_stop:
            return Status.ACCESS_DENIED
        if self._motion is not None:
            return Status.ALREADY_RUNNING
        if not self._referenced and command != Command.HOMING:
            return Status.NOT_INITIALIZED
        return None

    def _h_homing(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        refusal = self._motion_refusal(command)
        if refusal is not None:
            return [encode_reply(command, refusal)]
        direction = payload[0]
        if direction > 2:
            return [encode_reply(command, Status.INVALID_PARAMETER)]
        target = LIMITS.min_width_mm if direction == 2 else LIMITS.max_width_mm
        self._grasp_state = GraspingState.POSITIONING
        return [encode_reply(command, self._start_motion(conn, command, target, 100.0))]

    @staticmethod
    def _speed_ok(speed_mm_s: float) -> bool:
        return math.isfinite(speed_mm_s) and LIMITS.min_speed_mm_s <= speed_mm_s <= LIMITS.max_speed_mm_s

    @staticmethod
    def _width_ok(width_mm: float) -> bool:
        return math.isfinite(width_mm) and LIMITS.min_width_mm <= width_mm <= LIMITS.max_width_mm

    def _h_move(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        refusal = self._motion_refusal(command)
        if refusal is not None:
            return [encode_reply(command, refusal)]
        flags = payload[0]
        width, speed = struct.unpack_from("<ff", payload, 1)
        target = self._dyn.width_mm + width if flags & 1 else width
        if not (self._width_ok(target) and self._speed_ok(speed)):
            return [encode_reply(command, Status.RANGE_ERROR)]
        self._grasp_state = GraspingState.POSITIONING
        status = self._start_motion(conn, command, target, speed)
        assert self._motion is not None
        self._motion.stop_on_block = bool(flags & 2)
        return [encode_reply(command, status)]

    def _h_grasp_release(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        refusal = self._motion_refusal(command)
        if refusal is not None:
            return [encode_reply(command, refusal)]
        width, speed = struct.unpack("<ff", payload)
        if not (self._width_ok(width) and self._speed_ok(speed)):
            return [encode_reply(command, Status.RANGE_ERROR)]
        if command == Command.GRASP:
            target = max(LIMITS.min_width_mm, width - self.config.clamp_travel_mm)
            self._grasp_state = GraspingState.GRIPPING
        else:
            target = width
            self._grasp_state = GraspingState.RELEASING
        return [encode_reply(command, self._start_motion(conn, command, target, speed))]

    def _h_stop(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        self._dyn.stop()
        self._abort_motion()
        if command == Command.FAST_STOP:
            self._enter_fast_stop()
        return [encode_reply(command, Status.SUCCESS)]

    def _h_ack(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        if payload != ACK_FAULT_KEY:
            return [encode_reply(command, Status.INVALID_PARAMETER)]
        self._fast_stop = False
        return [encode_reply(command, Status.SUCCESS)]

    def _h_set(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        (value,) = struct.unpack("<f", payload)
        if command == Command.SET_ACCELERATION:
            if not (math.isfinite(value) and LIMITS.min_accel_mm_s2 <= value <= LIMITS.max_accel_mm_s2):
                return [encode_reply(command, Status.RANGE_ERROR)]
            self._accel_mm_s2 = value
            self._dyn.set_acceleration(value)
        else:
            if not (math.isfinite(value) and LIMITS.min_force_n <= value <= LIMITS.max_force_n):
                return [encode_reply(command, Status.RANGE_ERROR)]
            self._force_limit_n = value
            self._dyn.set_force_limit(value)
        return [encode_reply(command, Status.SUCCESS)]

    def _h_get_param(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        value = self._accel_mm_s2 if command == Command.GET_ACCELERATION else self._force_limit_n
        return [encode_reply(command, Status.SUCCESS, struct.pack("<f", value))]

    def _h_tare(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        return [encode_reply(command, Status.SUCCESS)]

    def _h_get_value(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        flags = payload[0]
        (period_ms,) = struct.unpack_from("<H", payload, 1)
        if flags & 1:
            if period_ms == 0:
                return [encode_reply(command, Status.INVALID_PARAMETER)]
            conn.auto_updates[command] = _AutoUpdate(
                period_s=period_ms / 1000.0,
                only_on_change=bool(flags & 2),
                next_due_s=self._now_s() + period_ms / 1000.0,
            )
        else:
            conn.auto_updates.pop(command, None)
        return [encode_reply(command, Status.SUCCESS, self._value_data(command))]

    def _h_info(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        # type 0 (WSG 50), hardware rev 2, firmware 4.0.0 written as 0x0400, serial 0x1E7AC
        return [encode_reply(command, Status.SUCCESS, struct.pack("<BBHI", 0, 2, 0x0400, 0x1E7AC))]

    def _h_script(self, conn: Session, command: Command, payload: bytes) -> list[bytes]:
        width, speed = struct.unpack_from("<ff", payload, 1)
        status = Status.SUCCESS
        if command != Command.SCRIPT_READ:
            if self._fast_stop:
                status = Status.ACCESS_DENIED
            elif not self._referenced:
                status = Status.NOT_INITIALIZED
            elif command == Command.SCRIPT_POSITION:
                if not (self._width_ok(width) and self._speed_ok(speed)):
                    status = Status.RANGE_ERROR
                else:
                    self._abort_motion()
                    self._dyn.set_target(width, speed)
                    self._stats["script"] += 1
                    self._blocked_latched = False
            else:  # SCRIPT_SPEED: drive towards an end at |speed|; speed 0 holds
                if not math.isfinite(speed) or abs(speed) > LIMITS.max_speed_mm_s:
                    status = Status.RANGE_ERROR
                else:
                    self._abort_motion()
                    if abs(speed) < LIMITS.min_speed_mm_s:
                        self._dyn.stop()
                    else:
                        end = LIMITS.max_width_mm if speed > 0 else LIMITS.min_width_mm
                        self._dyn.set_target(end, abs(speed))
                    self._stats["script"] += 1
                    self._blocked_latched = False
        return [encode_script_reply(command, status, self._script_reply())]

    _HANDLERS: ClassVar[dict[Command, Callable[[WSG50SimDevice, Session, Command, bytes], list[bytes]]]] = {
        Command.DISCONNECT: _h_disconnect,
        Command.HOMING: _h_homing,
        Command.MOVE: _h_move,
        Command.STOP: _h_stop,
        Command.FAST_STOP: _h_stop,
        Command.ACK_FAULT: _h_ack,
        Command.GRASP: _h_grasp_release,
        Command.RELEASE: _h_grasp_release,
        Command.SET_ACCELERATION: _h_set,
        Command.SET_FORCE_LIMIT: _h_set,
        Command.GET_ACCELERATION: _h_get_param,
        Command.GET_FORCE_LIMIT: _h_get_param,
        Command.TARE_FORCE: _h_tare,
        Command.GET_SYSTEM_STATE: _h_get_value,
        Command.GET_GRASPING_STATE: _h_get_value,
        Command.GET_WIDTH: _h_get_value,
        Command.GET_SPEED: _h_get_value,
        Command.GET_FORCE: _h_get_value,
        Command.GET_SYSTEM_INFO: _h_info,
        Command.SCRIPT_READ: _h_script,
        Command.SCRIPT_POSITION: _h_script,
        Command.SCRIPT_SPEED: _h_script,
    }

    # ------------------------------------------------------------------ auto updates
    def _push_auto_updates(self) -> None:
        now = self._now_s()
        for conn in list(self._sessions):
            for cid, upd in conn.auto_updates.items():
                if now < upd.next_due_s:
                    continue
                upd.next_due_s = max(upd.next_due_s + upd.period_s, now)
                data = self._value_data(cid)
                if upd.only_on_change and data == upd.last_data:
                    continue
                upd.last_data = data
                self._queue(conn, encode_reply(cid, Status.SUCCESS, data))
