"""Socket client for the Weiss WSG 50 (TCP), plus an adapter to :class:`letac.interfaces.Gripper`.

One reader thread owns the receiving side of the socket: it decodes frames with
:class:`~letac.hardware.wsg50.protocol.FrameDecoder` and sorts them by command id into
per-id reply queues and "latest value" slots, so auto-update pushes, script-mode replies and
ordinary request/reply pairs can interleave freely. Every wait has a deadline (``timeout_s``
for replies, ``motion_timeout_s`` for the final answer of a motion), so nothing hangs; a lost
connection wakes every waiter with :class:`WSG50ConnectionError`.

Fault handling: ``connect()`` acknowledges any pending fault (a previous client may have left
the gripper in FAST STOP by closing without announcement), ``close()`` announces the disconnect
(0x07) so this client does not do that itself. Idempotent reads are retried once when a reply
was lost to a CRC error; motion commands are never retried (a second goal could move the fingers
unexpectedly). A reply that arrives after its request timed out is discarded, not mistaken for
the answer to the next request.

Script mode (``start_position_stream``): a timer thread sends one frame per tick at a fixed rate;
the newest goal given to :meth:`WSG50.set_goal` wins, older unsent goals are dropped; ticks
without a new goal send a script read (0xB0) so the state stays fresh.

Units: mm, mm/s, mm/s^2, N, s.
"""

from __future__ import annotations

import contextlib
import math
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from letac.hardware.wsg50.protocol import (
    AUTO_UPDATE_COMMANDS,
    MOTION_COMMANDS,
    Command,
    Frame,
    FrameDecoder,
    GraspingState,
    RejectedFrame,
    Reply,
    ScriptReply,
    StateBits,
    Status,
    SystemInfo,
    WSG50CommandError,
    WSG50ConnectionError,
    WSG50Error,
    WSG50ProtocolError,
    WSG50TimeoutError,
    command_name,
    decode_f32,
    decode_grasping_state,
    decode_reply,
    decode_script_reply,
    decode_system_info,
    decode_system_state,
    encode_ack_fault,
    encode_frame,
    encode_get,
    encode_grasp,
    encode_homing,
    encode_move,
    encode_release,
    encode_script_goal,
    encode_set_f32,
    status_fix,
)

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "WSG50", "PositionStreamStats"]

DEFAULT_HOST = "192.168.1.20"
DEFAULT_PORT = 1000
_QUEUE_LEN = 64


@dataclass(frozen=True)
class PositionStreamStats:
    """Counters of the script-mode stream since it started.

    ``ticks`` frames sent, ``goals_sent`` of them position goals (the rest script reads),
    ``goals_dropped`` goals replaced by a newer one before they were sent, ``replies`` answers
    received, ``errors`` ticks that failed (timeout, error status), ``missed_ticks`` ticks skipped
    because the previous one overran its period.
    """

    ticks: int
    goals_sent: int
    goals_dropped: int
    replies: int
    errors: int
    missed_ticks: int
    elapsed_s: float
    last_error: str

    @property
    def reply_rate_hz(self) -> float:
        """Answered frames per second since the stream started."""
        return self.replies / self.elapsed_s if self.elapsed_s > 0 else 0.0


class _CrcLost:
    """Queue marker: a frame with this id arrived with a bad CRC."""


_CRC_LOST = _CrcLost()


class _CrcLostError(WSG50ProtocolError):
    """The answer a request waited for arrived with a bad CRC."""


class _ReplyBox:
    """Per-command-id storage filled by the reader thread (guarded by the client's condition)."""

    __slots__ = ("latest", "latest_time_s", "queue", "stale", "stale_until_s")

    def __init__(self) -> None:
        self.queue: deque[Reply | WSG50ProtocolError | _CrcLost] = deque(maxlen=_QUEUE_LEN)
        self.latest: Reply | None = None
        self.latest_time_s = 0.0
        self.stale = 0  # replies still expected for requests that already timed out
        self.stale_until_s = 0.0


class WSG50:
    """A WSG 50 gripper over TCP.

    ``WSG50(host, port, timeout_s)`` does not connect; call :meth:`connect` or use it as a
    context manager. ``timeout_s`` bounds every request/reply exchange; ``motion_timeout_s``
    bounds the wait for the final answer of homing/move/grasp/release.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        timeout_s: float = 1.0,
        *,
        motion_timeout_s: float = 20.0,
        acknowledge_on_connect: bool = True,
        default_speed_mm_s: float = 50.0,
    ) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise WSG50Error(f"timeout_s must be a positive number of seconds, got {timeout_s}")
        if not (math.isfinite(motion_timeout_s) and motion_timeout_s > 0):
            raise WSG50Error(f"motion_timeout_s must be positive, got {motion_timeout_s}")
        self.host = host
        self.port = int(port)
        self.timeout_s = float(timeout_s)
        self.motion_timeout_s = float(motion_timeout_s)
        self.acknowledge_on_connect = acknowledge_on_connect
        self.default_speed_mm_s = float(default_speed_mm_s)
        self._sock: socket.socket | None = None
        self._reader: threading.Thread | None = None
        self._decoder = FrameDecoder(max_payload=256)
        self._cond = threading.Condition()
        self._boxes: dict[int, _ReplyBox] = {}
        self._send_lock = threading.Lock()
        self._id_locks: dict[int, threading.Lock] = {}
        self._id_locks_guard = threading.Lock()
        self._lost: str | None = None
        self._closing = False
        self._callbacks: dict[int, Callable[[Reply], None]] = {}
        self._auto: set[int] = set()
        self._stream: _PositionStream | None = None
        self.protocol_errors = 0

    # ------------------------------------------------------------------ connection
    @property
    def connected(self) -> bool:
        """True while the socket is open and the reader has not seen it fail."""
        return self._sock is not None and self._lost is None

    @property
    def crc_errors(self) -> int:
        """Frames from the gripper dropped for a bad CRC since this client was made."""
        return self._decoder.crc_errors

    def connect(self) -> WSG50:
        """Open the TCP connection, start the reader and (by default) acknowledge any fault."""
        if self._sock is not None:
            return self
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
        except OSError as exc:
            raise WSG50ConnectionError(
                f"cannot reach the WSG 50 at {self.host}:{self.port} ({exc}); check the cable, the IP "
                "address (web interface: Settings > Network) and that no other client holds it"
            ) from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(0.05)  # the reader wakes up this often to check for close and stalls
        self._decoder.reset()
        with self._cond:
            self._boxes.clear()
            self._lost = None
            self._closing = False
        self._auto.clear()
        self._sock = sock
        self._reader = threading.Thread(
            target=self._read_loop, args=(sock,), name="wsg50-reader", daemon=True
        )
        self._reader.start()
        if self.acknowledge_on_connect:
            try:
                self.acknowledge_fault()
            except WSG50Error:
                self._shutdown_socket()
                raise
        return self

    def close(self) -> None:
        """Stop streams, announce the disconnect (so the gripper stays out of FAST STOP), close."""
        if self._sock is None:
            return
        self.stop_position_stream()
        if self._lost is None:
            for cid in list(self._auto):
                with contextlib.suppress(WSG50Error):
                    self.stop_auto_update(cid)
            with contextlib.suppress(WSG50Error):
                self._transact(Command.DISCONNECT, encode_frame(Command.DISCONNECT), min(self.timeout_s, 0.5))
        self._shutdown_socket()

    def reconnect(self) -> WSG50:
        """Close (announced if still possible) and connect again, acknowledging the fault."""
        self.close()
        return self.connect()

    def _shutdown_socket(self) -> None:
        sock = self._sock
        with self._cond:
            self._closing = True
            if self._lost is None:
                self._lost = "closed by this client"
            self._cond.notify_all()
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
            sock.close()
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(timeout=1.0)
        self._reader = None
        self._sock = None

    def __enter__(self) -> WSG50:
        return self.connect()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ reader thread
    def _read_loop(self, sock: socket.socket) -> None:
        quiet_since = time.monotonic()
        while True:
            try:
                data = sock.recv(4096)
            except TimeoutError:
                # A partial frame that stopped growing (corrupted length): rescan behind it.
                if self._decoder.buffered and time.monotonic() - quiet_since > 0.2:
                    self._dispatch(self._decoder.resync(), self._decoder.pop_rejected())
                    quiet_since = time.monotonic()
                if self._closing:
                    return
                continue
            except OSError as exc:
                self._mark_lost(f"connection error ({exc})")
                return
            if not data:
                self._mark_lost("the gripper closed the connection")
                return
            quiet_since = time.monotonic()
            frames = self._decoder.feed(data)
            self._dispatch(frames, self._decoder.pop_rejected())

    def _mark_lost(self, why: str) -> None:
        with self._cond:
            if self._lost is None:
                self._lost = why
            self._cond.notify_all()

    def _dispatch(self, frames: list[Frame], rejected: list[RejectedFrame]) -> None:
        if not frames and not rejected:
            return
        now = time.monotonic()
        callbacks: list[tuple[Callable[[Reply], None], Reply]] = []
        with self._cond:
            for bad in rejected:  # tell a waiter at once that its answer was lost to a bad CRC
                bad_box = self._boxes.get(bad.command_id)
                if bad_box is not None and bad_box.stale == 0:
                    bad_box.queue.append(_CRC_LOST)
            for frame in frames:
                box = self._boxes.setdefault(frame.command_id, _ReplyBox())
                try:
                    reply: Reply | WSG50ProtocolError = decode_reply(frame)
                except WSG50ProtocolError as exc:
                    self.protocol_errors += 1
                    reply = exc
                if box.stale > 0:
                    if now <= box.stale_until_s:
                        box.stale -= 1
                        continue
                    box.stale = 0
                box.queue.append(reply)
                if isinstance(reply, Reply):
                    box.latest = reply
                    box.latest_time_s = now
                    callback = self._callbacks.get(frame.command_id)
                    if callback is not None:
                        callbacks.append((callback, reply))
            self._cond.notify_all()
        for callback, reply in callbacks:
            with contextlib.suppress(Exception):  # a user callback must not kill the reader
                callback(reply)

    # ------------------------------------------------------------------ request/reply core
    def _id_lock(self, command_id: int) -> threading.Lock:
        with self._id_locks_guard:
            lock = self._id_locks.get(command_id)
            if lock is None:
                lock = self._id_locks[command_id] = threading.Lock()
            return lock

    def _send(self, data: bytes) -> None:
        sock = self._sock
        if sock is None or self._lost is not None:
            why = self._lost or "never connected"
            raise WSG50ConnectionError(
                f"not connected to the WSG 50 at {self.host}:{self.port} ({why}); "
                "call connect() or reconnect()",
            )
        with self._send_lock:
            try:
                sock.sendall(data)
            except OSError as exc:
                self._mark_lost(f"send failed ({exc})")
                raise WSG50ConnectionError(
                    f"lost the WSG 50 at {self.host}:{self.port} while sending ({exc}); call reconnect()"
                ) from None

    def _clear_queue(self, command_id: int) -> None:
        with self._cond:
            box = self._boxes.setdefault(command_id, _ReplyBox())
            box.queue.clear()

    def _wait(
        self,
        command_id: int,
        timeout_s: float,
        what: str,
        *,
        crc_before: int | None = None,
        ignore_crc_loss: bool = False,
    ) -> Reply:
        """Next reply with ``command_id`` within ``timeout_s``; raises on timeout or a lost link.

        A frame of this id lost to a bad CRC raises at once (``_CrcLostError``) unless
        ``ignore_crc_loss`` (motion commands: the final answer still follows a lost pending one).
        """
        deadline_s = time.monotonic() + timeout_s
        if crc_before is None:
            crc_before = self._decoder.crc_errors
        with self._cond:
            box = self._boxes.setdefault(command_id, _ReplyBox())
            while True:
                while box.queue and box.queue[0] is _CRC_LOST and ignore_crc_loss:
                    box.queue.popleft()
                if box.queue:
                    break
                if self._lost is not None:
                    raise WSG50ConnectionError(
                        f"lost the WSG 50 at {self.host}:{self.port} waiting for {what} "
                        f"({self._lost}); call reconnect() (it acknowledges the FAST STOP)",
                        command=command_id,
                    )
                remaining = deadline_s - time.monotonic()
                if remaining <= 0:
                    crc_lost = self._decoder.crc_errors - crc_before
                    if crc_lost == 0:
                        # The answer may still come: drop it then, do not hand it to the next request.
                        box.stale += 1
                        box.stale_until_s = time.monotonic() + 10.0 * self.timeout_s
                    note = f", {crc_lost} frame(s) with a bad CRC arrived meanwhile" if crc_lost else ""
                    raise WSG50TimeoutError(
                        f"no answer from the WSG 50 at {self.host}:{self.port} to {what} within "
                        f"{timeout_s:.2f} s{note}; check the connection or raise timeout_s",
                        command=command_id,
                    )
                self._cond.wait(remaining)
            item = box.queue.popleft()
        if isinstance(item, _CrcLost):
            raise _CrcLostError(
                f"the answer of the WSG 50 at {self.host}:{self.port} to {what} arrived with a bad CRC; "
                "check the cable/network (EMI, a second client) and retry",
                command=command_id,
            )
        if isinstance(item, WSG50ProtocolError):
            raise item
        return item

    def _transact(self, command_id: int, frame: bytes, timeout_s: float | None = None) -> Reply:
        """Send one request and return its (first) reply; retries idempotent reads after a CRC loss."""
        timeout = self.timeout_s if timeout_s is None else timeout_s
        retries = 1 if _is_idempotent(command_id) else 0
        with self._id_lock(command_id):
            for attempt in range(retries + 1):
                self._clear_queue(command_id)
                crc_before = self._decoder.crc_errors
                self._send(frame)
                try:
                    return self._wait(
                        command_id,
                        timeout,
                        command_name(command_id),
                        crc_before=crc_before,
                        ignore_crc_loss=command_id in MOTION_COMMANDS,
                    )
                except _CrcLostError:
                    if attempt < retries:
                        continue
                    raise
                except WSG50TimeoutError:
                    if attempt < retries and self._decoder.crc_errors > crc_before:
                        continue
                    raise
        raise AssertionError("unreachable")  # pragma: no cover

    def _check(self, reply: Reply, *, allow: tuple[Status, ...] = (Status.SUCCESS,)) -> Reply:
        if reply.status not in allow:
            raise WSG50CommandError(
                f"WSG 50 refused {command_name(reply.command_id)}: {reply.status.name} "
                f"({int(reply.status)}); {status_fix(reply.status)}",
                command=reply.command_id,
                status=reply.status,
            )
        return reply

    def _simple(self, command_id: int, frame: bytes) -> Reply:
        return self._check(self._transact(command_id, frame))

    # ------------------------------------------------------------------ motion
    def _motion(self, command_id: int, frame: bytes, wait: bool, timeout_s: float | None) -> Status:
        reply = self._check(self._transact(command_id, frame), allow=(Status.CMD_PENDING, Status.SUCCESS))
        if reply.status is Status.SUCCESS or not wait:
            return reply.status
        return self.wait_motion(command_id, timeout_s)

    def wait_motion(self, command_id: int, timeout_s: float | None = None) -> Status:
        """Wait for the final answer of a running motion command; raises on a non-success status."""
        timeout = self.motion_timeout_s if timeout_s is None else timeout_s
        deadline_s = time.monotonic() + timeout
        what = f"the end of {command_name(command_id)}"
        with self._id_lock(command_id):
            while True:  # a late first answer (pending) is followed by the final one
                remaining_s = max(deadline_s - time.monotonic(), 1e-3)
                reply = self._wait(command_id, remaining_s, what, ignore_crc_loss=True)
                if not reply.pending:
                    return self._check(reply).status

    def home(self, direction: int = 0, *, wait: bool = True, timeout_s: float | None = None) -> Status:
        """Reference the fingers (direction 0 default, 1 open, 2 close); waits for the end by default."""
        return self._motion(Command.HOMING, encode_homing(direction), wait, timeout_s)

    def move(
        self,
        width_mm: float,
        speed_mm_s: float | None = None,
        *,
        relative: bool = False,
        stop_on_block: bool = False,
        wait: bool = True,
        timeout_s: float | None = None,
    ) -> Status:
        """Pre-position the fingers to ``width_mm`` at ``speed_mm_s`` (default speed if None)."""
        frame = encode_move(width_mm, self._speed(speed_mm_s), relative=relative, stop_on_block=stop_on_block)
        return self._motion(Command.MOVE, frame, wait, timeout_s)

    def grasp(
        self,
        width_mm: float,
        speed_mm_s: float | None = None,
        *,
        wait: bool = True,
        timeout_s: float | None = None,
    ) -> Status:
        """Grasp a part of nominal ``width_mm`` with the current force limit."""
        frame = encode_grasp(width_mm, self._speed(speed_mm_s))
        return self._motion(Command.GRASP, frame, wait, timeout_s)

    def release(
        self,
        width_mm: float,
        speed_mm_s: float | None = None,
        *,
        wait: bool = True,
        timeout_s: float | None = None,
    ) -> Status:
        """Release the part, opening to ``width_mm``."""
        frame = encode_release(width_mm, self._speed(speed_mm_s))
        return self._motion(Command.RELEASE, frame, wait, timeout_s)

    def _speed(self, speed_mm_s: float | None) -> float:
        """``speed_mm_s``, or the default speed when None (mm/s)."""
        return self.default_speed_mm_s if speed_mm_s is None else speed_mm_s

    def stop(self) -> None:
        """Stop the fingers (a running motion ends with CMD_ABORTED)."""
        self._simple(Command.STOP, encode_frame(Command.STOP))

    def fast_stop(self) -> None:
        """Emergency stop: the gripper refuses motion until :meth:`acknowledge_fault`."""
        self._simple(Command.FAST_STOP, encode_frame(Command.FAST_STOP))

    def acknowledge_fault(self) -> None:
        """Clear a FAST STOP or another fault."""
        self._simple(Command.ACK_FAULT, encode_ack_fault())

    # ------------------------------------------------------------------ parameters
    def set_acceleration(self, accel_mm_s2: float) -> None:
        """Finger acceleration in mm/s^2 (the gripper accepts 100-5000)."""
        self._simple(Command.SET_ACCELERATION, encode_set_f32(Command.SET_ACCELERATION, accel_mm_s2))

    def get_acceleration(self) -> float:
        """Current acceleration setting in mm/s^2."""
        return decode_f32(self._simple(Command.GET_ACCELERATION, encode_frame(Command.GET_ACCELERATION)))

    def set_force_limit(self, force_n: float) -> None:
        """Grip-force limit in N (the gripper accepts 5-80); grasps use it."""
        self._simple(Command.SET_FORCE_LIMIT, encode_set_f32(Command.SET_FORCE_LIMIT, force_n))

    def get_force_limit(self) -> float:
        """Current grip-force limit in N."""
        return decode_f32(self._simple(Command.GET_FORCE_LIMIT, encode_frame(Command.GET_FORCE_LIMIT)))

    def tare_force(self) -> None:
        """Zero the force sensor (only with force-measuring fingers)."""
        self._simple(Command.TARE_FORCE, encode_frame(Command.TARE_FORCE))

    # ------------------------------------------------------------------ readings
    def _read_value(self, command_id: int) -> Reply:
        if command_id in self._auto:
            latest = self.latest(command_id)
            if latest is not None:
                return latest[1]
        return self._simple(command_id, encode_get(command_id))

    def read_width(self) -> float:
        """Finger width in mm (from the auto-update stream when one runs)."""
        return decode_f32(self._read_value(Command.GET_WIDTH))

    def read_speed(self) -> float:
        """Finger speed in mm/s."""
        return decode_f32(self._read_value(Command.GET_SPEED))

    def read_force(self) -> float:
        """Grip force in N (motor-current estimate)."""
        return decode_f32(self._read_value(Command.GET_FORCE))

    def read_system_state(self) -> StateBits:
        """System state bits (referenced, moving, fast stop, script running, ...)."""
        return decode_system_state(self._read_value(Command.GET_SYSTEM_STATE))

    def read_grasping_state(self) -> GraspingState:
        """Grasping state (idle, holding, no part, ...)."""
        return decode_grasping_state(self._read_value(Command.GET_GRASPING_STATE))

    def read_system_info(self) -> SystemInfo:
        """Device type, hardware and firmware revision, serial number."""
        return decode_system_info(
            self._simple(Command.GET_SYSTEM_INFO, encode_frame(Command.GET_SYSTEM_INFO))
        )

    # ------------------------------------------------------------------ auto update
    def start_auto_update(
        self,
        command_id: int,
        period_ms: int = 20,
        *,
        only_on_change: bool = False,
        callback: Callable[[Reply], None] | None = None,
    ) -> None:
        """Make the gripper push ``command_id`` (width/speed/force/state) every ``period_ms``.

        The reader thread keeps the newest push (see :meth:`latest`) and calls ``callback`` with
        each one (from the reader thread: keep it short).
        """
        if command_id not in AUTO_UPDATE_COMMANDS:
            raise WSG50Error(
                f"{command_name(command_id)} has no auto-update; use one of the get commands 0x40-0x45"
            )
        if not 1 <= period_ms <= 0xFFFF:
            raise WSG50Error(f"period_ms must be within 1..65535, got {period_ms}")
        with self._cond:
            if callback is not None:
                self._callbacks[command_id] = callback
        self._simple(
            command_id,
            encode_get(command_id, auto_update=True, only_on_change=only_on_change, period_ms=period_ms),
        )
        self._auto.add(command_id)

    def stop_auto_update(self, command_id: int) -> None:
        """Stop the pushes of ``command_id``."""
        self._auto.discard(command_id)
        with self._cond:
            self._callbacks.pop(command_id, None)
        self._simple(command_id, encode_get(command_id))

    def latest(self, command_id: int) -> tuple[float, Reply] | None:
        """(monotonic receive time in s, reply) of the newest frame with ``command_id``, if any."""
        with self._cond:
            box = self._boxes.get(command_id)
            if box is None or box.latest is None:
                return None
            return box.latest_time_s, box.latest

    # ------------------------------------------------------------------ script mode
    def script_read(self) -> ScriptReply:
        """Script-mode state read (0xB0): width, speed, forces, low state bits."""
        return self._script(Command.SCRIPT_READ, 0.0, 0.0)

    def script_goal(self, width_mm: float, speed_mm_s: float | None = None) -> ScriptReply:
        """Send one script-mode position goal (0xB1) and return the gripper's answer."""
        return self._script(Command.SCRIPT_POSITION, width_mm, self._speed(speed_mm_s))

    def script_speed(self, speed_mm_s: float) -> ScriptReply:
        """Send one script-mode speed goal (0xB2; positive opens)."""
        return self._script(Command.SCRIPT_SPEED, 0.0, speed_mm_s)

    def _script(self, command_id: int, width_mm: float, speed_mm_s: float) -> ScriptReply:
        reply = self._transact(command_id, encode_script_goal(command_id, width_mm, speed_mm_s))
        return decode_script_reply(self._check(reply))

    def start_position_stream(self, rate_hz: float = 30.0, speed_mm_s: float | None = None) -> None:
        """Start streaming script-mode goals at ``rate_hz`` (one frame per tick, newest goal wins)."""
        if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= 5000.0):
            raise WSG50Error(f"rate_hz must be in (0, 5000], got {rate_hz}")
        if self._stream is not None:
            self.stop_position_stream()
        self._stream = _PositionStream(self, rate_hz, self._speed(speed_mm_s))
        self._stream.start()

    def set_goal(self, width_mm: float, speed_mm_s: float | None = None) -> None:
        """Give the stream a new position goal (replaces any goal not yet sent); never blocks."""
        stream = self._stream
        if stream is None:
            raise WSG50Error("no position stream runs; call start_position_stream() first")
        # the reader marks the link lost a tick before the stream thread ends: refuse on either
        if not stream.alive or not self.connected:
            raise WSG50ConnectionError(
                f"the position stream to {self.host}:{self.port} stopped "
                f"({stream.stats().last_error or self._lost}); "
                "call reconnect() and start_position_stream() again"
            )
        stream.set_goal(width_mm, speed_mm_s)

    def stop_position_stream(self) -> PositionStreamStats | None:
        """Stop the stream thread (waits for its current tick) and return its counters."""
        stream = self._stream
        self._stream = None
        if stream is None:
            return None
        stream.stop()
        return stream.stats()

    @property
    def stream_state(self) -> tuple[float, ScriptReply] | None:
        """(monotonic time, newest script-mode reply) of the running stream, if any."""
        stream = self._stream
        return None if stream is None else stream.latest()

    def stream_stats(self) -> PositionStreamStats | None:
        """Counters of the running stream."""
        stream = self._stream
        return None if stream is None else stream.stats()


def _is_idempotent(command_id: int) -> bool:
    return command_id in AUTO_UPDATE_COMMANDS or command_id in (
        Command.GET_ACCELERATION,
        Command.GET_FORCE_LIMIT,
        Command.GET_SYSTEM_INFO,
        Command.SCRIPT_READ,
        Command.ACK_FAULT,
        Command.STOP,
        Command.DISCONNECT,
        Command.SET_ACCELERATION,
        Command.SET_FORCE_LIMIT,
    )


class _PositionStream:
    """Timer thread of the script-mode stream (see :meth:`WSG50.start_position_stream`)."""

    def __init__(self, client: WSG50, rate_hz: float, speed_mm_s: float) -> None:
        self._client = client
        self._period_s = 1.0 / rate_hz
        self._speed_mm_s = speed_mm_s
        self._lock = threading.Lock()
        self._goal: tuple[float, float] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="wsg50-stream", daemon=True)
        self._latest: tuple[float, ScriptReply] | None = None
        self._counts = {"ticks": 0, "goals": 0, "dropped": 0, "replies": 0, "errors": 0, "missed": 0}
        self._last_error = ""
        self._t_start = 0.0
        self._t_end: float | None = None

    def start(self) -> None:
        self._t_start = time.monotonic()
        self._thread.start()

    @property
    def alive(self) -> bool:
        """False once the stream thread ended (stopped, or the connection was lost)."""
        return self._thread.is_alive()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=self._client.timeout_s + 1.0)
        self._t_end = time.monotonic()

    def set_goal(self, width_mm: float, speed_mm_s: float | None) -> None:
        speed = self._speed_mm_s if speed_mm_s is None else speed_mm_s
        with self._lock:
            if self._goal is not None:
                self._counts["dropped"] += 1
            self._goal = (float(width_mm), float(speed))

    def latest(self) -> tuple[float, ScriptReply] | None:
        with self._lock:
            return self._latest

    def stats(self) -> PositionStreamStats:
        with self._lock:
            c = dict(self._counts)
            err = self._last_error
        end = self._t_end if self._t_end is not None else time.monotonic()
        return PositionStreamStats(
            ticks=c["ticks"],
            goals_sent=c["goals"],
            goals_dropped=c["dropped"],
            replies=c["replies"],
            errors=c["errors"],
            missed_ticks=c["missed"],
            elapsed_s=end - self._t_start,
            last_error=err,
        )

    def _run(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set():
            with self._lock:
                goal, self._goal = self._goal, None
                self._counts["ticks"] += 1
                if goal is not None:
                    self._counts["goals"] += 1
            try:
                if goal is None:
                    reply = self._client.script_read()
                else:
                    reply = self._client.script_goal(goal[0], goal[1])
                with self._lock:
                    self._latest = (time.monotonic(), reply)
                    self._counts["replies"] += 1
            except WSG50ConnectionError as exc:
                with self._lock:
                    self._counts["errors"] += 1
                    self._last_error = str(exc)
                return
            except WSG50Error as exc:
                with self._lock:
                    self._counts["errors"] += 1
                    self._last_error = str(exc)
            next_s += self._period_s
            now = time.monotonic()
            if now > next_s:
                missed = int((now - next_s) / self._period_s)
                if missed:
                    with self._lock:
                        self._counts["missed"] += missed
                    next_s += missed * self._period_s
            else:
                self._stop.wait(next_s - now)
