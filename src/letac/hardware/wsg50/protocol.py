"""Weiss WSG 50 binary command protocol: framing, CRC, command encoders, reply decoders.

Pure functions and small classes only: no sockets, no threads, no clocks. The socket client
(:mod:`letac.hardware.wsg50.client`) and the simulated gripper
(:mod:`letac.hardware.wsg50.sim_server`) both speak through this module, so the wire format is
written once.

Units on the wire: width mm, speed mm/s, acceleration mm/s^2, force N, periods ms. Multi-byte
fields are little-endian; floats are IEEE-754 binary32.

Frame layout (both directions)::

    AA AA AA | id (u8) | length N (u16) | payload (N bytes) | CRC-16 (u16) over all previous bytes

A reply's payload starts with a u16 status code (:class:`Status`) followed by the return values.
The CRC is *not* a library preset: the table is the MSB-first CCITT table of polynomial 0x1021,
but each byte is folded in the reflected way, ``crc = TABLE[(crc ^ b) & 0xFF] ^ (crc >> 8)``,
from 0xFFFF with no final xor. Running it over a whole frame including its stored CRC gives 0,
but that residue test is weaker than it looks: this mixed update is not invertible, so some
corrupted CRC fields also give 0. The decoder therefore compares the CRC of the header and
payload with the stored value (equal for every valid frame, and exact for corrupted CRC fields).
"""

from __future__ import annotations

import math
import struct
from collections import deque
from dataclasses import dataclass
from enum import IntEnum, IntFlag

from letac.errors import DeviceError, DeviceTimeoutError, ProtocolError

__all__ = [
    "ACK_FAULT_KEY",
    "AUTO_UPDATE_COMMANDS",
    "CRC_TABLE",
    "DEFAULT_MAX_PAYLOAD",
    "LIMITS",
    "MOTION_COMMANDS",
    "PREAMBLE",
    "Command",
    "Frame",
    "FrameDecoder",
    "GraspingState",
    "GripperLimitsOnWire",
    "RejectedFrame",
    "Reply",
    "ScriptReply",
    "StateBits",
    "Status",
    "SystemInfo",
    "WSG50CommandError",
    "WSG50ConnectionError",
    "WSG50Error",
    "WSG50ProtocolError",
    "WSG50TimeoutError",
    "command_name",
    "crc16",
    "decode_f32",
    "decode_grasping_state",
    "decode_reply",
    "decode_script_reply",
    "decode_system_info",
    "decode_system_state",
    "encode_ack_fault",
    "encode_frame",
    "encode_get",
    "encode_grasp",
    "encode_homing",
    "encode_move",
    "encode_release",
    "encode_reply",
    "encode_script_goal",
    "encode_script_reply",
    "encode_set_f32",
    "expected_request_length",
    "status_fix",
]

PREAMBLE = b"\xaa\xaa\xaa"
HEADER_LEN = 6  # preamble (3) + id (1) + length (2)
CRC_LEN = 2
ACK_FAULT_KEY = b"ack"
#: Largest payload the decoder accepts; longer "frames" are treated as garbage (the WSG 50's
#: own replies are at most a few dozen bytes), so a corrupted length field cannot stall it.
DEFAULT_MAX_PAYLOAD = 1024


def _build_crc_table() -> tuple[int, ...]:
    """MSB-first CCITT table for polynomial 0x1021 (entry i starts from i << 8)."""
    table = []
    for i in range(256):
        value = i << 8
        for _ in range(8):
            value = ((value << 1) ^ 0x1021) if value & 0x8000 else (value << 1)
            value &= 0xFFFF
        table.append(value)
    return tuple(table)


CRC_TABLE: tuple[int, ...] = _build_crc_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = 0xFFFF) -> int:
    """The WSG 50's CRC-16 of ``data`` (start value ``crc``, default 0xFFFF, no final xor)."""
    table = CRC_TABLE
    for byte in bytes(data):
        crc = table[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc


class Command(IntEnum):
    """Command ids (a reply repeats its request's id)."""

    DISCONNECT = 0x07
    HOMING = 0x20
    MOVE = 0x21
    STOP = 0x22
    FAST_STOP = 0x23
    ACK_FAULT = 0x24
    GRASP = 0x25
    RELEASE = 0x26
    SET_ACCELERATION = 0x30
    GET_ACCELERATION = 0x31
    SET_FORCE_LIMIT = 0x32
    GET_FORCE_LIMIT = 0x33
    TARE_FORCE = 0x38
    GET_SYSTEM_STATE = 0x40
    GET_GRASPING_STATE = 0x41
    GET_WIDTH = 0x43
    GET_SPEED = 0x44
    GET_FORCE = 0x45
    GET_SYSTEM_INFO = 0x50
    SCRIPT_READ = 0xB0
    SCRIPT_POSITION = 0xB1
    SCRIPT_SPEED = 0xB2


#: Commands that answer twice: CMD_PENDING first, then the final status.
MOTION_COMMANDS: frozenset[int] = frozenset({Command.HOMING, Command.MOVE, Command.GRASP, Command.RELEASE})
#: Get commands that accept the (flags, period) auto-update payload.
AUTO_UPDATE_COMMANDS: frozenset[int] = frozenset(
    {
        Command.GET_SYSTEM_STATE,
        Command.GET_GRASPING_STATE,
        Command.GET_WIDTH,
        Command.GET_SPEED,
        Command.GET_FORCE,
    }
)


class Status(IntEnum):
    """Status codes at the start of every reply payload."""

    SUCCESS = 0
    NOT_AVAILABLE = 1
    NO_SENSOR = 2
    NOT_INITIALIZED = 3
    ALREADY_RUNNING = 4
    FEATURE_NOT_SUPPORTED = 5
    INCONSISTENT_DATA = 6
    TIMEOUT = 7
    READ_ERROR = 8
    WRITE_ERROR = 9
    INSUFFICIENT_RESOURCES = 10
    CHECKSUM_ERROR = 11
    NO_PARAM_EXPECTED = 12
    NOT_ENOUGH_PARAMS = 13
    CMD_UNKNOWN = 14
    CMD_FORMAT_ERROR = 15
    ACCESS_DENIED = 16
    ALREADY_OPEN = 17
    CMD_FAILED = 18
    CMD_ABORTED = 19
    INVALID_HANDLE = 20
    NOT_FOUND = 21
    NOT_OPEN = 22
    IO_ERROR = 23
    INVALID_PARAMETER = 24
    INDEX_OUT_OF_BOUNDS = 25
    CMD_PENDING = 26
    OVERRUN = 27
    RANGE_ERROR = 28
    AXIS_BLOCKED = 29
    FILE_EXISTS = 30


_STATUS_FIXES: dict[Status, str] = {
    Status.ALREADY_RUNNING: "a motion is running; call stop() first",
    Status.ACCESS_DENIED: "the gripper is in FAST STOP or locked; call acknowledge_fault()",
    Status.CMD_UNKNOWN: "the gripper does not know this command (script mode needs the Lua script running)",
    Status.CHECKSUM_ERROR: "the gripper saw a corrupted frame; check the cable/network and retry",
    Status.RANGE_ERROR: "a value is outside the gripper's limits (width 0-110 mm, speed 0.1-420 mm/s)",
    Status.INVALID_PARAMETER: "a parameter is invalid; check the value against the gripper's limits",
    Status.NOT_INITIALIZED: "the gripper is not referenced; call home() first",
    Status.CMD_ABORTED: "the motion was aborted by a stop or fast stop",
    Status.AXIS_BLOCKED: "the fingers were blocked before reaching the goal; check for obstacles",
    Status.CMD_FAILED: "the command failed (for a grasp: no part found); check the goal width",
    Status.CMD_FORMAT_ERROR: "the request payload had the wrong length; this is a client bug",
    Status.NOT_ENOUGH_PARAMS: "the request payload was too short; this is a client bug",
}


def status_fix(status: Status) -> str:
    """A short hint on what to do about a non-success status."""
    return _STATUS_FIXES.get(status, "see the WSG 50 command-set manual for this status")


class StateBits(IntFlag):
    """System state bits returned by GET_SYSTEM_STATE (0x40)."""

    REFERENCED = 1 << 0
    MOVING = 1 << 1
    BLOCKED_MINUS = 1 << 2
    BLOCKED_PLUS = 1 << 3
    SOFT_LIMIT_MINUS = 1 << 4
    SOFT_LIMIT_PLUS = 1 << 5
    AXIS_STOPPED = 1 << 6
    TARGET_POS_REACHED = 1 << 7
    OVERDRIVE = 1 << 8
    FORCE_CONTROL = 1 << 9
    FAST_STOP = 1 << 12
    TEMP_WARNING = 1 << 13
    TEMP_ERROR = 1 << 14
    POWER_ERROR = 1 << 15
    CURRENT_ERROR = 1 << 16
    FINGER_FAULT = 1 << 17
    CMD_ERROR = 1 << 18
    SCRIPT_RUNNING = 1 << 19
    SCRIPT_ERROR = 1 << 20


class GraspingState(IntEnum):
    """Grasping state returned by GET_GRASPING_STATE (0x41)."""

    IDLE = 0
    GRIPPING = 1
    NO_PART = 2
    PART_LOST = 3
    HOLDING = 4
    RELEASING = 5
    POSITIONING = 6
    ERROR = 7


@dataclass(frozen=True)
class GripperLimitsOnWire:
    """Value ranges the WSG 50 enforces on its commands (it replies RANGE_ERROR outside)."""

    min_width_mm: float = 0.0
    max_width_mm: float = 110.0
    min_speed_mm_s: float = 0.1
    max_speed_mm_s: float = 420.0
    min_accel_mm_s2: float = 100.0
    max_accel_mm_s2: float = 5000.0
    min_force_n: float = 5.0
    max_force_n: float = 80.0


LIMITS = GripperLimitsOnWire()


# --------------------------------------------------------------------------------------------
# Errors (typed, each names the gripper's status where there is one)
# --------------------------------------------------------------------------------------------


class WSG50Error(DeviceError):
    """Base class of WSG 50 failures; ``status`` is the gripper's status code when it sent one."""

    def __init__(self, message: str, *, command: int | None = None, status: Status | None = None) -> None:
        super().__init__(message)
        self.command = command
        self.status = status


class WSG50CommandError(WSG50Error):
    """The gripper answered a command with a non-success status."""


class WSG50TimeoutError(WSG50Error, DeviceTimeoutError):
    """The gripper did not answer within the timeout."""


class WSG50ProtocolError(WSG50Error, ProtocolError):
    """A reply was malformed (wrong payload length, unexpected id)."""


class WSG50ConnectionError(WSG50Error):
    """The TCP connection could not be opened or was lost."""


def command_name(command_id: int) -> str:
    """Readable name of a command id (``0x21 MOVE``)."""
    try:
        return f"0x{command_id:02X} {Command(command_id).name}"
    except ValueError:
        return f"0x{command_id:02X}"


# --------------------------------------------------------------------------------------------
# Frames
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Frame:
    """One valid frame: its command id and payload (CRC already checked)."""

    command_id: int
    payload: bytes


@dataclass(frozen=True, slots=True)
class RejectedFrame:
    """A candidate frame whose CRC did not match (kept so a server can answer CHECKSUM_ERROR)."""

    command_id: int
    length: int


def encode_frame(command_id: int, payload: bytes = b"") -> bytes:
    """Complete frame bytes (preamble, id, length, payload, CRC) for one message."""
    if not 0 <= command_id <= 0xFF:
        raise ValueError(f"command id {command_id} does not fit in one byte")
    if len(payload) > 0xFFFF:
        raise ValueError(f"payload of {len(payload)} bytes is longer than 65535")
    body = PREAMBLE + struct.pack("<BH", command_id, len(payload)) + payload
    return body + struct.pack("<H", crc16(body))


class FrameDecoder:
    """Incremental frame decoder for a byte stream of arbitrary chunks.

    ``feed(chunk)`` returns the frames completed by ``chunk`` (possibly none, possibly several).
    It resynchronises on garbage, on corrupted frames (CRC mismatch: counted, then the search
    restarts one byte after the false preamble, so a real frame hidden inside is still found) and
    on impossible lengths (above ``max_payload``). Its work per byte is bounded and its buffer
    never exceeds one maximal frame, so it can neither crash nor hang on any input.
    """

    def __init__(self, max_payload: int = DEFAULT_MAX_PAYLOAD, keep_rejected: int = 64) -> None:
        if not 0 <= max_payload <= 0xFFFF:
            raise ValueError("max_payload must be within 0..65535")
        self.max_payload = max_payload
        self._buf = bytearray()
        self._rejected: deque[RejectedFrame] = deque(maxlen=keep_rejected)
        self.frames_ok = 0
        self.crc_errors = 0
        self.bytes_discarded = 0
        self.oversize_lengths = 0

    @property
    def buffered(self) -> int:
        """Bytes held waiting for the rest of a frame."""
        return len(self._buf)

    def pop_rejected(self) -> list[RejectedFrame]:
        """Frames dropped for a bad CRC since the last call (oldest first)."""
        out = list(self._rejected)
        self._rejected.clear()
        return out

    def reset(self) -> None:
        """Forget any partial frame (after a reconnect)."""
        self._buf.clear()

    def resync(self) -> list[Frame]:
        """Give up on the partial frame at the head of the buffer and rescan the rest.

        For a stream that went quiet with a candidate frame still incomplete (a corrupted length
        field can make it wait for bytes that never come): the caller calls this after a quiet
        period, and any complete frames behind the false start are returned.
        """
        if not self._buf:
            return []
        self._discard(1)
        return self.feed(b"")

    def _discard(self, count: int) -> None:
        del self._buf[:count]
        self.bytes_discarded += count

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """Add bytes; return every frame they complete, in stream order."""
        self._buf += data
        frames: list[Frame] = []
        buf = self._buf
        while True:
            start = buf.find(PREAMBLE)
            if start < 0:
                # Keep a trailing AA or AA AA: it may begin a preamble.
                keep = 0
                while keep < min(2, len(buf)) and buf[len(buf) - 1 - keep] == 0xAA:
                    keep += 1
                self._discard(len(buf) - keep)
                return frames
            if start:
                self._discard(start)
            if len(buf) < HEADER_LEN:
                return frames
            command_id = buf[3]
            length = buf[4] | (buf[5] << 8)
            if length > self.max_payload:
                self.oversize_lengths += 1
                self._discard(1)
                continue
            total = HEADER_LEN + length + CRC_LEN
            if len(buf) < total:
                return frames
            stored_crc = buf[total - 2] | (buf[total - 1] << 8)
            if crc16(memoryview(buf)[: total - CRC_LEN]) == stored_crc:
                frames.append(Frame(command_id, bytes(buf[HEADER_LEN : HEADER_LEN + length])))
                self.frames_ok += 1
                del buf[:total]
            else:
                self.crc_errors += 1
                self._rejected.append(RejectedFrame(command_id, length))
                self._discard(1)


# --------------------------------------------------------------------------------------------
# Request encoders (client -> gripper)
# --------------------------------------------------------------------------------------------


def _f32(value: float, name: str) -> bytes:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return struct.pack("<f", value)


def encode_homing(direction: int = 0) -> bytes:
    """HOMING frame; direction 0 default, 1 open (positive), 2 close (negative)."""
    if direction not in (0, 1, 2):
        raise ValueError("homing direction must be 0 (default), 1 (open) or 2 (close)")
    return encode_frame(Command.HOMING, bytes([direction]))


def encode_move(
    width_mm: float, speed_mm_s: float, *, relative: bool = False, stop_on_block: bool = False
) -> bytes:
    """MOVE (pre-position) frame: flags bit0 relative, bit1 stop on block; width; speed."""
    flags = (1 if relative else 0) | (2 if stop_on_block else 0)
    payload = bytes([flags]) + _f32(width_mm, "width_mm") + _f32(speed_mm_s, "speed_mm_s")
    return encode_frame(Command.MOVE, payload)


def encode_grasp(width_mm: float, speed_mm_s: float) -> bytes:
    """GRASP frame: nominal part width and speed; the force is the current force limit."""
    return encode_frame(Command.GRASP, _f32(width_mm, "width_mm") + _f32(speed_mm_s, "speed_mm_s"))


def encode_release(width_mm: float, speed_mm_s: float) -> bytes:
    """RELEASE frame: opening width and speed."""
    return encode_frame(Command.RELEASE, _f32(width_mm, "width_mm") + _f32(speed_mm_s, "speed_mm_s"))


def encode_ack_fault() -> bytes:
    """ACKNOWLEDGE FAULT frame with its fixed key ``"ack"``."""
    return encode_frame(Command.ACK_FAULT, ACK_FAULT_KEY)


def encode_set_f32(command_id: int, value: float) -> bytes:
    """A set command with one float (acceleration mm/s^2 or force limit N)."""
    return encode_frame(command_id, _f32(value, "value"))


def encode_get(
    command_id: int, *, auto_update: bool = False, only_on_change: bool = False, period_ms: int = 0
) -> bytes:
    """A get command; with ``auto_update`` the gripper pushes a reply every ``period_ms``.

    ``encode_get(id)`` asks for one reply (payload ``00 00 00``). Commands without the
    auto-update payload (GET_ACCELERATION, GET_FORCE_LIMIT, GET_SYSTEM_INFO) take none.
    """
    if command_id not in AUTO_UPDATE_COMMANDS:
        if auto_update:
            raise ValueError(f"{command_name(command_id)} has no auto-update mode")
        return encode_frame(command_id)
    if not 0 <= period_ms <= 0xFFFF:
        raise ValueError("period_ms must be within 0..65535")
    flags = (1 if auto_update else 0) | (2 if only_on_change else 0)
    return encode_frame(command_id, struct.pack("<BH", flags, period_ms))


def encode_script_goal(command_id: int, width_mm: float, speed_mm_s: float) -> bytes:
    """Script-mode frame (0xB0 read, 0xB1 position goal, 0xB2 speed goal): u8 0 + width + speed."""
    if command_id not in (Command.SCRIPT_READ, Command.SCRIPT_POSITION, Command.SCRIPT_SPEED):
        raise ValueError(f"{command_name(command_id)} is not a script-mode command")
    return encode_frame(command_id, b"\x00" + _f32(width_mm, "width_mm") + _f32(speed_mm_s, "speed_mm_s"))


# --------------------------------------------------------------------------------------------
# Replies
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Reply:
    """A decoded reply: command id, status and the return values that follow the status."""

    command_id: int
    status: Status
    data: bytes

    @property
    def ok(self) -> bool:
        """True for SUCCESS."""
        return self.status is Status.SUCCESS

    @property
    def pending(self) -> bool:
        """True for the CMD_PENDING first answer of a motion command."""
        return self.status is Status.CMD_PENDING


def encode_reply(command_id: int, status: Status | int, data: bytes = b"") -> bytes:
    """A reply frame (what the gripper sends): status u16 then ``data``."""
    return encode_frame(command_id, struct.pack("<H", int(status)) + data)


def decode_reply(frame: Frame) -> Reply:
    """Split a reply frame into status and data; unknown status codes are a protocol error."""
    if len(frame.payload) < 2:
        raise WSG50ProtocolError(
            f"reply to {command_name(frame.command_id)} has {len(frame.payload)} payload bytes, "
            "fewer than the 2-byte status; check that the peer is a WSG 50",
            command=frame.command_id,
        )
    code = frame.payload[0] | (frame.payload[1] << 8)
    try:
        status = Status(code)
    except ValueError:
        raise WSG50ProtocolError(
            f"reply to {command_name(frame.command_id)} carries unknown status {code}; "
            "check the firmware version",
            command=frame.command_id,
        ) from None
    return Reply(frame.command_id, status, frame.payload[2:])


def _need(reply: Reply, size: int) -> None:
    if len(reply.data) < size:
        raise WSG50ProtocolError(
            f"reply to {command_name(reply.command_id)} carries {len(reply.data)} data bytes, "
            f"expected {size}; check the firmware version",
            command=reply.command_id,
            status=reply.status,
        )


def decode_f32(reply: Reply) -> float:
    """The single float of a width/speed/force/acceleration/force-limit reply."""
    _need(reply, 4)
    return float(struct.unpack_from("<f", reply.data)[0])


def decode_system_state(reply: Reply) -> StateBits:
    """The u32 state bits of a GET_SYSTEM_STATE reply."""
    _need(reply, 4)
    return StateBits(struct.unpack_from("<I", reply.data)[0] & 0x1FFFFF)


def decode_grasping_state(reply: Reply) -> GraspingState:
    """The u8 grasping state of a GET_GRASPING_STATE reply."""
    _need(reply, 1)
    try:
        return GraspingState(reply.data[0])
    except ValueError:
        raise WSG50ProtocolError(
            f"unknown grasping state {reply.data[0]}; check the firmware version", command=reply.command_id
        ) from None


@dataclass(frozen=True, slots=True)
class SystemInfo:
    """GET_SYSTEM_INFO: device type, hardware revision, firmware revision, serial number."""

    device_type: int
    hardware_revision: int
    firmware_revision: int
    serial_number: int


def decode_system_info(reply: Reply) -> SystemInfo:
    """The fields of a GET_SYSTEM_INFO reply."""
    _need(reply, 8)
    return SystemInfo(*struct.unpack_from("<BBHI", reply.data))


@dataclass(frozen=True, slots=True)
class ScriptReply:
    """Script-mode reply: low byte of the state bits and five floats (mm, mm/s, N)."""

    state_low: int
    width_mm: float
    speed_mm_s: float
    motor_force_n: float
    finger0_force_n: float
    finger1_force_n: float

    @property
    def state_bits(self) -> StateBits:
        """The eight low state bits (referenced, moving, blocked, ..., target reached)."""
        return StateBits(self.state_low)


_SCRIPT_DATA = struct.Struct("<B5f")


def encode_script_reply(command_id: int, status: Status | int, reply: ScriptReply) -> bytes:
    """A 23-byte-payload script-mode reply frame (the simulated gripper's side)."""
    data = _SCRIPT_DATA.pack(
        reply.state_low & 0xFF,
        reply.width_mm,
        reply.speed_mm_s,
        reply.motor_force_n,
        reply.finger0_force_n,
        reply.finger1_force_n,
    )
    return encode_reply(command_id, status, data)


def decode_script_reply(reply: Reply) -> ScriptReply:
    """The state byte and five floats of a 0xB0/0xB1/0xB2 reply."""
    _need(reply, _SCRIPT_DATA.size)
    state_low, *values = _SCRIPT_DATA.unpack_from(reply.data)
    return ScriptReply(state_low, *(float(v) for v in values))


def expected_request_length(command_id: int) -> int | None:
    """Payload length a request must have (``None``: any, or unknown command)."""
    lengths = {
        Command.DISCONNECT: 0,
        Command.HOMING: 1,
        Command.MOVE: 9,
        Command.STOP: 0,
        Command.FAST_STOP: 0,
        Command.ACK_FAULT: 3,
        Command.GRASP: 8,
        Command.RELEASE: 8,
        Command.SET_ACCELERATION: 4,
        Command.GET_ACCELERATION: 0,
        Command.SET_FORCE_LIMIT: 4,
        Command.GET_FORCE_LIMIT: 0,
        Command.TARE_FORCE: 0,
        Command.GET_SYSTEM_STATE: 3,
        Command.GET_GRASPING_STATE: 3,
        Command.GET_WIDTH: 3,
        Command.GET_SPEED: 3,
        Command.GET_FORCE: 3,
        Command.GET_SYSTEM_INFO: 0,
        Command.SCRIPT_READ: 9,
        Command.SCRIPT_POSITION: 9,
        Command.SCRIPT_SPEED: 9,
    }
    try:
        return lengths.get(Command(command_id))
    except ValueError:
        return None
