"""WSG 50 wire format: every test vector of ../shared/wsg50-protocol.md, CRC checks, codecs.

The vectors are copied into this file as bytes (the shared file is not needed at test time);
the CRC is also checked against a bit-by-bit reading of its description, written independently
of the table-driven code under test.
"""

from __future__ import annotations

import struct

import pytest

from letac.errors import DeviceError, ProtocolError
from letac.hardware.wsg50 import protocol as wp


def hexbytes(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


# Vectors from wsg50-protocol.md, section "Test vectors".
VECTOR_HOMING = hexbytes("AA AA AA 20 01 00 00 8F 83")
VECTOR_ACK = hexbytes("AA AA AA 24 03 00 61 63 6B DC B9")
VECTOR_MOVE = hexbytes("AA AA AA 21 09 00 00 00 00 48 42 00 00 C8 42 47 4C")
VECTOR_STOP = hexbytes("AA AA AA 22 00 00 0E 76")
VECTOR_PENDING_HOMING = hexbytes("AA AA AA 20 02 00 1A 00 FC 32")


def crc_bitwise(data: bytes) -> int:
    """The CRC as the shared file describes it, one bit at a time (no table).

    TABLE[i] is i << 8 pushed through eight MSB-first shifts with polynomial 0x1021; the update
    is crc = TABLE[(crc ^ byte) & 0xFF] ^ (crc >> 8).
    """

    def table_entry(i: int) -> int:
        v = i << 8
        for _ in range(8):
            top = v & 0x8000
            v = (v << 1) & 0xFFFF
            if top:
                v ^= 0x1021
        return v

    crc = 0xFFFF
    for byte in data:
        crc = table_entry((crc ^ byte) & 0xFF) ^ (crc >> 8)
    return crc


def test_crc_check_values_of_the_shared_file() -> None:
    assert wp.crc16(b"123456789") == 0x6EB4
    assert wp.crc16(b"\xaa\xaa\xaa") == 0x50F5
    assert crc_bitwise(b"123456789") == 0x6EB4


def test_crc_is_not_a_library_preset() -> None:
    import binascii

    assert binascii.crc_hqx(b"123456789", 0xFFFF) != wp.crc16(b"123456789")


def test_crc_matches_bitwise_reading(rng) -> None:
    for n in (0, 1, 2, 7, 64, 300):
        data = rng.integers(0, 256, size=n, dtype="uint8").tobytes()
        assert wp.crc16(data) == crc_bitwise(data)


def test_crc_chaining_equals_one_pass() -> None:
    data = b"letac wsg50 crc chaining"
    assert wp.crc16(data[10:], wp.crc16(data[:10])) == wp.crc16(data)


@pytest.mark.parametrize(
    ("encoded", "vector"),
    [
        (wp.encode_homing(), VECTOR_HOMING),
        (wp.encode_homing(0), VECTOR_HOMING),
        (wp.encode_ack_fault(), VECTOR_ACK),
        (wp.encode_move(50.0, 100.0), VECTOR_MOVE),
        (wp.encode_frame(wp.Command.STOP), VECTOR_STOP),
        (wp.encode_reply(wp.Command.HOMING, wp.Status.CMD_PENDING), VECTOR_PENDING_HOMING),
    ],
    ids=["homing", "homing-explicit", "ack", "move-50-100", "stop", "pending-reply"],
)
def test_encoders_reproduce_vectors(encoded: bytes, vector: bytes) -> None:
    assert encoded == vector


@pytest.mark.parametrize(
    "vector", [VECTOR_HOMING, VECTOR_ACK, VECTOR_MOVE, VECTOR_STOP, VECTOR_PENDING_HOMING]
)
def test_vectors_have_zero_crc_residue_and_decode(vector: bytes) -> None:
    assert wp.crc16(vector) == 0  # "the CRC run over everything ... ends at 0"
    frames = wp.FrameDecoder().feed(vector)
    assert len(frames) == 1
    assert wp.encode_frame(frames[0].command_id, frames[0].payload) == vector


def test_vector_fields_decode() -> None:
    (move,) = wp.FrameDecoder().feed(VECTOR_MOVE)
    assert move.command_id == wp.Command.MOVE
    flags, width, speed = struct.unpack("<Bff", move.payload)
    assert (flags, width, speed) == (0, 50.0, 100.0)
    (ack,) = wp.FrameDecoder().feed(VECTOR_ACK)
    assert ack.payload == b"ack"
    (pending,) = wp.FrameDecoder().feed(VECTOR_PENDING_HOMING)
    reply = wp.decode_reply(pending)
    assert reply.command_id == wp.Command.HOMING
    assert reply.status is wp.Status.CMD_PENDING and reply.pending and not reply.ok
    assert reply.data == b""


def test_move_flags() -> None:
    frame = wp.encode_move(10.0, 20.0, relative=True, stop_on_block=True)
    (decoded,) = wp.FrameDecoder().feed(frame)
    assert decoded.payload[0] == 0b11


def test_get_payloads() -> None:
    (one,) = wp.FrameDecoder().feed(wp.encode_get(wp.Command.GET_WIDTH))
    assert one.payload == bytes.fromhex("000000")
    (auto,) = wp.FrameDecoder().feed(wp.encode_get(wp.Command.GET_WIDTH, auto_update=True, period_ms=20))
    assert auto.payload == bytes.fromhex("011400")  # the shared file's example: every 20 ms
    (no_args,) = wp.FrameDecoder().feed(wp.encode_get(wp.Command.GET_FORCE_LIMIT))
    assert no_args.payload == b""
    with pytest.raises(ValueError):
        wp.encode_get(wp.Command.GET_FORCE_LIMIT, auto_update=True)


def test_status_codes_and_state_bits_match_the_table() -> None:
    assert wp.Status.SUCCESS == 0 and wp.Status.ALREADY_RUNNING == 4 and wp.Status.CHECKSUM_ERROR == 11
    assert wp.Status.CMD_UNKNOWN == 14 and wp.Status.ACCESS_DENIED == 16 and wp.Status.CMD_FAILED == 18
    assert wp.Status.CMD_ABORTED == 19 and wp.Status.CMD_PENDING == 26 and wp.Status.AXIS_BLOCKED == 29
    assert wp.Status.FILE_EXISTS == 30 and len(wp.Status) == 31
    assert wp.StateBits.REFERENCED == 1 << 0 and wp.StateBits.FORCE_CONTROL == 1 << 9
    assert wp.StateBits.FAST_STOP == 1 << 12 and wp.StateBits.SCRIPT_RUNNING == 1 << 19
    assert wp.StateBits.SCRIPT_ERROR == 1 << 20
    assert [g.value for g in wp.GraspingState] == list(range(8))


def test_reply_decoders_roundtrip() -> None:
    def reply_of(frame: bytes) -> wp.Reply:
        (decoded,) = wp.FrameDecoder().feed(frame)
        return wp.decode_reply(decoded)

    width = reply_of(wp.encode_reply(wp.Command.GET_WIDTH, wp.Status.SUCCESS, struct.pack("<f", 42.5)))
    assert wp.decode_f32(width) == 42.5
    bits = wp.StateBits.REFERENCED | wp.StateBits.FAST_STOP | wp.StateBits.SCRIPT_RUNNING
    state = reply_of(wp.encode_reply(wp.Command.GET_SYSTEM_STATE, 0, struct.pack("<I", int(bits))))
    assert wp.decode_system_state(state) == bits
    grasp = reply_of(wp.encode_reply(wp.Command.GET_GRASPING_STATE, 0, bytes([4])))
    assert wp.decode_grasping_state(grasp) is wp.GraspingState.HOLDING
    info = reply_of(wp.encode_reply(wp.Command.GET_SYSTEM_INFO, 0, struct.pack("<BBHI", 0, 2, 0x400, 99)))
    assert wp.decode_system_info(info) == wp.SystemInfo(0, 2, 0x400, 99)
    script = wp.ScriptReply(0x81, 30.0, -5.0, 7.0, 3.5, 3.5)
    frame = wp.encode_script_reply(wp.Command.SCRIPT_POSITION, wp.Status.SUCCESS, script)
    assert len(frame) == 6 + 2 + 23  # header + CRC + 23 payload bytes, as the shared file says
    decoded = wp.decode_script_reply(reply_of(frame))
    assert decoded == script
    assert decoded.state_bits == wp.StateBits.REFERENCED | wp.StateBits.TARGET_POS_REACHED


def test_malformed_replies_raise_protocol_errors() -> None:
    with pytest.raises(ProtocolError):
        wp.decode_reply(wp.Frame(0x43, b"\x00"))  # no room for the status
    with pytest.raises(ProtocolError):
        wp.decode_reply(wp.Frame(0x43, b"\xff\x00"))  # status 255 does not exist
    short = wp.decode_reply(wp.Frame(0x43, b"\x00\x00\x01"))
    with pytest.raises(ProtocolError):
        wp.decode_f32(short)
    with pytest.raises(DeviceError):  # protocol errors are device errors (the CLI prints them)
        wp.decode_script_reply(short)


def test_encoders_refuse_non_finite_values() -> None:
    with pytest.raises(ValueError):
        wp.encode_move(float("nan"), 10.0)
    with pytest.raises(ValueError):
        wp.encode_grasp(10.0, float("inf"))
    with pytest.raises(ValueError):
        wp.encode_frame(256)


def test_decoder_split_merged_garbage_and_bad_crc() -> None:
    good = [VECTOR_HOMING, VECTOR_MOVE, VECTOR_STOP]
    bad = bytearray(VECTOR_ACK)
    bad[-1] ^= 0x01
    stream = b"\x00\xaa\x13" + good[0] + bytes(bad) + b"\xaa\xaa" + good[1] + good[2]
    decoder = wp.FrameDecoder()
    out: list[wp.Frame] = []
    for i in range(0, len(stream), 3):  # three bytes at a time
        out += decoder.feed(stream[i : i + 3])
    assert [wp.encode_frame(f.command_id, f.payload) for f in out] == good
    assert decoder.crc_errors >= 1
    rejected = decoder.pop_rejected()
    assert any(r.command_id == wp.Command.ACK_FAULT for r in rejected)


def test_decoder_rejects_a_corrupted_crc_even_when_the_residue_is_zero() -> None:
    # This CRC's byte update is not invertible, so some wrong CRC fields still leave residue 0;
    # the decoder compares the stored CRC instead. Find such a field and check it is refused.
    body = VECTOR_STOP[:-2]
    good_crc = wp.crc16(body)
    fakes = [c for c in range(65536) if c != good_crc and wp.crc16(body + struct.pack("<H", c)) == 0]
    assert fakes, "expected the residue test to accept at least one wrong CRC field"
    decoder = wp.FrameDecoder()
    assert decoder.feed(body + struct.pack("<H", fakes[0])) == []
    assert decoder.crc_errors == 1


def test_decoder_oversize_length_and_resync() -> None:
    decoder = wp.FrameDecoder(max_payload=16)
    # A false header claiming 0x0400 bytes is skipped at once (longer than max_payload).
    assert decoder.feed(b"\xaa\xaa\xaa\x01\x00\x04" + VECTOR_STOP) == [wp.Frame(0x22, b"")]
    assert decoder.oversize_lengths == 1
    # A false header claiming 10 bytes holds the next frame until resync() gives it up.
    decoder = wp.FrameDecoder(max_payload=16)
    assert decoder.feed(b"\xaa\xaa\xaa\x01\x0a\x00" + VECTOR_STOP) == []
    assert decoder.resync() == [wp.Frame(0x22, b"")]


def test_decoder_on_pathological_streams_stays_bounded() -> None:
    decoder = wp.FrameDecoder(max_payload=64)
    assert decoder.feed(b"\xaa" * 20_000) == []  # endless preambles: id 0xAA, length 0xAAAA > max
    assert decoder.buffered < 6  # at most an incomplete header waits
    # Many false headers with the largest allowed length, then a real frame.
    false_header = b"\xaa\xaa\xaa\x01\x40\x00"
    out = decoder.feed(false_header * 200 + VECTOR_STOP)
    out += decoder.feed(b"\x00" * 80)  # enough bytes to complete and reject every false candidate
    assert wp.Frame(0x22, b"") in out
    assert decoder.buffered <= 6 + 64 + 2
