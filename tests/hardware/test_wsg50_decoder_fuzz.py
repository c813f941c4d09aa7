"""Property-based fuzzing of the WSG 50 frame decoder (hypothesis, bounded examples).

Invariants: feeding any bytes in any chunking never raises and never holds more than one
maximal frame; every frame it returns re-encodes to bytes present in the input (it never
invents a frame); valid frames separated by garbage, split and merged arbitrarily, all come
out in order; a frame with a corrupted CRC field never comes out.
"""

from __future__ import annotations

import itertools

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from letac.hardware.wsg50 import protocol as wp

MAX_PAYLOAD = 64
FUZZ = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)

frames_st = st.builds(
    lambda cid, payload: wp.encode_frame(cid, payload),
    st.integers(0, 255),
    st.binary(max_size=MAX_PAYLOAD),
)


def feed_in_chunks(decoder: wp.FrameDecoder, data: bytes, cuts: list[int]) -> list[wp.Frame]:
    points = sorted({min(c, len(data)) for c in cuts} | {0, len(data)})
    out: list[wp.Frame] = []
    for a, b in itertools.pairwise(points):
        out += decoder.feed(data[a:b])
        assert decoder.buffered <= 6 + MAX_PAYLOAD + 2
    return out


def drain(decoder: wp.FrameDecoder) -> list[wp.Frame]:
    """What a quiet stream gives up eventually (the client calls resync() after 0.2 s of silence)."""
    out: list[wp.Frame] = []
    for _ in range(6 + MAX_PAYLOAD + 2):
        if not decoder.buffered:
            break
        out += decoder.resync()
    assert decoder.buffered == 0
    return out


def is_subsequence(needle: list[bytes], hay: list[bytes]) -> bool:
    it = iter(hay)
    return all(any(x == y for y in it) for x in needle)


@pytest.mark.timeout(60)
@FUZZ
@given(st.binary(max_size=600), st.lists(st.integers(0, 600), max_size=20))
def test_garbage_never_crashes_and_never_invents_frames(data: bytes, cuts: list[int]) -> None:
    decoder = wp.FrameDecoder(max_payload=MAX_PAYLOAD)
    out = feed_in_chunks(decoder, data, cuts) + drain(decoder)
    for frame in out:
        assert wp.encode_frame(frame.command_id, frame.payload) in data


@pytest.mark.timeout(60)
@FUZZ
@given(st.lists(frames_st, min_size=1, max_size=8), st.lists(st.integers(0, 800), max_size=30))
def test_split_and_merged_frames_come_out_in_order(frames: list[bytes], cuts: list[int]) -> None:
    decoder = wp.FrameDecoder(max_payload=MAX_PAYLOAD)
    out = feed_in_chunks(decoder, b"".join(frames), cuts)
    assert [wp.encode_frame(f.command_id, f.payload) for f in out] == frames
    assert decoder.buffered == 0 and decoder.crc_errors == 0


@pytest.mark.timeout(60)
@FUZZ
@given(
    st.lists(st.tuples(st.binary(max_size=40), frames_st), min_size=1, max_size=6),
    st.binary(max_size=40),
    st.lists(st.integers(0, 800), max_size=30),
)
def test_frames_survive_garbage_between_them(
    pieces: list[tuple[bytes, bytes]], tail: bytes, cuts: list[int]
) -> None:
    frames = [f for _, f in pieces]
    stream = b"".join(g + f for g, f in pieces) + tail
    decoder = wp.FrameDecoder(max_payload=MAX_PAYLOAD)
    out = feed_in_chunks(decoder, stream, cuts) + drain(decoder)
    encoded = [wp.encode_frame(f.command_id, f.payload) for f in out]
    assert is_subsequence(frames, encoded)
    for e in encoded:
        assert e in stream


@pytest.mark.timeout(60)
@FUZZ
@given(
    st.lists(frames_st, min_size=1, max_size=6),
    st.data(),
    st.lists(st.integers(0, 800), max_size=30),
)
def test_bad_crc_frames_are_dropped_and_the_rest_decoded(
    frames: list[bytes], data: st.DataObject, cuts: list[int]
) -> None:
    bad_index = data.draw(st.integers(0, len(frames) - 1))
    flip = data.draw(st.integers(1, 0xFFFF))
    bad = bytearray(frames[bad_index])
    bad[-2] ^= flip & 0xFF
    bad[-1] ^= flip >> 8
    stream_frames = [*frames[:bad_index], bytes(bad), *frames[bad_index + 1 :]]
    decoder = wp.FrameDecoder(max_payload=MAX_PAYLOAD)
    out = feed_in_chunks(decoder, b"".join(stream_frames), cuts) + drain(decoder)
    encoded = [wp.encode_frame(f.command_id, f.payload) for f in out]
    assert bytes(bad) not in encoded
    expected = [f for i, f in enumerate(frames) if i != bad_index]
    assert is_subsequence(expected, encoded)
    assert decoder.crc_errors >= 1
