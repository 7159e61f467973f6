"""4-byte length framing."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agent.protocol import DEFAULT_MAX_FRAME_BYTES, FrameDecoder, FrameTooLarge, ProtocolError, encode_frame

PAYLOADS = [b"(time (now 1.00))", b"", b"(syn)" * 50]


def test_encode_frame() -> None:
    assert encode_frame("(syn)") == b"\x00\x00\x00\x05(syn)"
    assert encode_frame(b"ab") == b"\x00\x00\x00\x02ab"


def test_split_at_every_byte_boundary() -> None:
    stream = b"".join(encode_frame(p) for p in PAYLOADS)
    for i in range(len(stream) + 1):
        for j in range(i, len(stream) + 1, 7):
            d = FrameDecoder()
            got = d.feed(stream[:i]) + d.feed(stream[i:j]) + d.feed(stream[j:])
            assert got == PAYLOADS
            assert d.pending_bytes == 0


def test_byte_by_byte() -> None:
    stream = b"".join(encode_frame(p) for p in PAYLOADS)
    d = FrameDecoder()
    got = [p for b in stream for p in d.feed(bytes([b]))]
    assert got == PAYLOADS


def test_several_frames_in_one_chunk_and_a_partial_tail() -> None:
    d = FrameDecoder()
    tail = encode_frame(b"next")
    assert d.feed(b"".join(encode_frame(p) for p in PAYLOADS) + tail[:5]) == PAYLOADS
    assert d.pending_bytes == 5
    assert d.feed(tail[5:]) == [b"next"]


def test_oversize_frame() -> None:
    d = FrameDecoder(max_frame_bytes=10)
    assert d.feed(encode_frame(b"x" * 10)) == [b"x" * 10]
    with pytest.raises(FrameTooLarge) as exc:
        d.feed(struct.pack(">I", 11))
    assert exc.value.size_bytes == 11 and isinstance(exc.value, ProtocolError)
    with pytest.raises(FrameTooLarge):  # the stream stays broken
        d.feed(encode_frame(b"ok"))


def test_default_limit_is_64_kib() -> None:
    d = FrameDecoder()
    assert d.max_frame_bytes == DEFAULT_MAX_FRAME_BYTES == 65536
    assert d.feed(encode_frame(b"y" * 65536)) == [b"y" * 65536]
    with pytest.raises(FrameTooLarge):
        d.feed(struct.pack(">I", 65537))


@settings(max_examples=100, deadline=None)
@given(st.lists(st.binary(max_size=300), max_size=8), st.lists(st.integers(1, 400), min_size=1, max_size=20))
def test_random_chunking(payloads: list[bytes], cuts: list[int]) -> None:
    stream = b"".join(encode_frame(p) for p in payloads)
    d = FrameDecoder()
    got: list[bytes] = []
    pos = 0
    for c in cuts * (len(stream) // sum(cuts) + 1):
        got += d.feed(stream[pos : pos + c])
        pos += c
    assert got == payloads
