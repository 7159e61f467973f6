"""4-byte big-endian length framing used on both server ports (reference §3.1)."""

from __future__ import annotations

import struct

from agent.protocol.errors import FrameTooLarge

HEADER_BYTES = 4
#: What a SimSpark server accepts from a client (agent or monitor port): the real server
#: reads at most 64 KiB per message and rejects a longer frame. The embedded server
#: applies the same limit; a receiver of server messages may allow more (see
#: ``agent.connection.MAX_PERCEPTION_FRAME_BYTES``).
MAX_CLIENT_FRAME_BYTES = 64 * 1024
#: ``FrameDecoder``'s default limit: the server-side one.
DEFAULT_MAX_FRAME_BYTES = MAX_CLIENT_FRAME_BYTES
_MAX_U32 = 0xFFFFFFFF


def encode_frame(payload: str | bytes) -> bytes:
    """Length prefix + payload (``str`` is encoded as UTF-8; the protocol itself is ASCII)."""
    data = payload.encode("utf-8") if isinstance(payload, str) else bytes(payload)
    if len(data) > _MAX_U32:
        raise ValueError(f"payload of {len(data)} bytes does not fit a 4-byte length")
    return struct.pack(">I", len(data)) + data


class FrameDecoder:
    """Incremental decoder: ``feed`` raw bytes as they arrive, get every complete payload.

    Handles frames split across reads and several frames per read. A header announcing
    more than ``max_frame_bytes`` raises ``FrameTooLarge``; the stream cannot be
    resynchronised, so every later ``feed`` raises it again (drop the connection).
    """

    def __init__(self, max_frame_bytes: int = DEFAULT_MAX_FRAME_BYTES) -> None:
        if max_frame_bytes < 0:
            raise ValueError("max_frame_bytes must be >= 0")
        self.max_frame_bytes = max_frame_bytes
        self._buf = bytearray()
        self._error: FrameTooLarge | None = None

    @property
    def pending_bytes(self) -> int:
        """Bytes received but not yet returned as a payload."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[bytes]:
        """Add ``data``; return the payloads completed by it (possibly none), in order."""
        if self._error is not None:
            raise self._error
        buf = self._buf
        buf += data
        out: list[bytes] = []
        pos = 0
        n = len(buf)
        while n - pos >= HEADER_BYTES:
            (size,) = struct.unpack_from(">I", buf, pos)
            if size > self.max_frame_bytes:
                del buf[:pos]
                self._error = FrameTooLarge(size, self.max_frame_bytes)
                raise self._error
            end = pos + HEADER_BYTES + size
            if end > n:
                break
            out.append(bytes(buf[pos + HEADER_BYTES : end]))
            pos = end
        if pos:
            del buf[:pos]
        return out
