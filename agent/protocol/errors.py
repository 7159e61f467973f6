"""The protocol codec's exceptions: one well-defined type for every bad input."""

from __future__ import annotations


class ProtocolError(ValueError):
    """Text or bytes from the other side that cannot be decoded (short reason in ``args[0]``)."""


class FrameTooLarge(ProtocolError):
    """A frame header announced more payload bytes than the decoder accepts.

    The stream cannot be resynchronised after this; the caller should drop the connection.
    """

    def __init__(self, size_bytes: int, max_bytes: int) -> None:
        super().__init__(f"frame of {size_bytes} bytes exceeds the limit of {max_bytes} bytes")
        self.size_bytes = size_bytes
        self.max_bytes = max_bytes
