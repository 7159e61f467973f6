"""The S-expression layer on its own."""

from __future__ import annotations

import json

import pytest

from agent.paths import traces_dir
from agent.protocol import ProtocolError
from agent.protocol.sexp import SExpError, dumps, dumps_all, parse, tokenize


def test_concatenated_lists() -> None:
    assert parse("(time (now 1.00))(GS (t 0.00))") == [["time", ["now", "1.00"]], ["GS", ["t", "0.00"]]]
    assert tokenize("(a (b c))") == ["(", "a", "(", "b", "c", ")", ")"]


def test_whitespace_and_empty_lists() -> None:
    assert parse("  ( a\t( )\n b ) ") == [["a", [], "b"]]
    assert parse("") == []


@pytest.mark.parametrize("text", ["(a", "a)", "(a))(", "((b)"])
def test_unbalanced(text: str) -> None:
    with pytest.raises(SExpError):
        parse(text)
    assert issubclass(SExpError, ProtocolError)


def test_dumps_round_trip() -> None:
    text = "(See (G1L (pol 1.00 2.00 3.00)) (P (team A) (id 1) (head (pol 1 2 3))))(x)"
    assert dumps_all(parse(text)) == text
    assert dumps("atom") == "atom"


def test_monitor_stream_parses() -> None:
    path = traces_dir() / "monitor_stream_realtime.jsonl"
    if not path.exists():
        pytest.skip("no monitor trace")
    lines = path.read_text().splitlines()[1:6]
    for line in lines:
        exprs = parse(json.loads(line)["recv"])
        assert exprs and isinstance(exprs[0], list)
