"""Reading a recorded session (``../shared/traces/*.jsonl``): one metadata line, then one JSON
record per cycle (``{"i": cycle, "recv": perception, "send": commands}``).

The one reader of the file format; ``agent inspect`` and ``agent-sim replay`` build on it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


class TraceError(ValueError):
    """A file that is not a trace; the message names the file, the line and the reason."""


def read_trace(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Metadata and the per-cycle records of a JSONL trace (blank lines skipped).

    Raises :class:`TraceError` on a line that is not a JSON object with a ``recv`` string: a
    replay cannot skip a cycle without shifting every later one. A ``recv`` the perception
    parser rejects is the caller's to count (a malformed server message, not a broken file).
    """
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as e:
        raise TraceError(f"{path}: not a text file, not a trace (byte {e.start} is not UTF-8)") from None
    if not lines:
        raise TraceError(f"{path}: empty file, not a trace")
    try:
        meta = json.loads(lines[0])
    except ValueError as e:
        raise TraceError(f"{path}:1: not a trace's metadata line ({e})") from None
    if not isinstance(meta, dict):
        raise TraceError(f"{path}:1: not a trace's metadata line (not a JSON object)")
    records = []
    for no, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except ValueError as e:
            raise TraceError(f"{path}:{no}: not a trace record ({e})") from None
        if not isinstance(rec, dict) or not isinstance(rec.get("recv"), str):
            raise TraceError(f"{path}:{no}: not a trace record (no 'recv' message)")
        records.append(rec)
    return meta, records
