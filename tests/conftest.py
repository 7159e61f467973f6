"""Shared fixtures."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType
from typing import Callable

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def benchmark_module() -> Callable[[str], ModuleType]:
    """Loader of a ``benchmarks/NAME.py`` script as a module (the folder is not a package)."""

    def load(name: str) -> ModuleType:
        spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load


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
