"""Shared loaders for the protocol tests: the real-server trace messages."""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import pytest

from agent.paths import traces_dir


def trace_files() -> list[Path]:
    return sorted(traces_dir().glob("nao*.jsonl"))


@lru_cache(maxsize=None)
def load_trace(name: str) -> tuple[dict, tuple[dict, ...]]:
    """(metadata, cycle records) of one trace file."""
    path = traces_dir() / name
    if not path.exists():
        pytest.skip(f"trace {name} not available")
    lines = path.read_text().splitlines()
    return json.loads(lines[0]), tuple(json.loads(line) for line in lines[1:])


def all_recv() -> list[str]:
    return [r["recv"] for f in trace_files() for r in load_trace(f.name)[1]]
