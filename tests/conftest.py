"""Shared fixtures."""

from __future__ import annotations

import pytest


@pytest.fixture
def server():
    """Factory of embedded TCP servers (``simulator.server.start_server`` kwargs) on free
    loopback ports, stopped after the test; a server-side error fails the test."""
    from simulator.server import start_server

    handles = []

    def make(**kw):
        h = start_server(**kw)
        handles.append(h)
        return h

    yield make
    for h in handles:
        h.stop()
        assert h.error is None, h.error
