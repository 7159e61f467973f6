"""Property tests: no input makes the parsers fail in any way but ``ProtocolError``."""

from __future__ import annotations

import logging
import re
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from agent.perception import Perception
from agent.protocol import ProtocolError, parse_agent_commands, parse_perception, parse_trainer_commands
from agent.protocol import sexp
from agent.protocol.perception_codec import parse_perception_tree
from agent.protocol.perception_fast import parse_canonical

from _protocol_data import all_recv

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
MESSAGES = all_recv()[::25]  # every 25th real message: vision and non-vision, both robot types
if not MESSAGES:
    pytestmark = pytest.mark.skip("no traces in shared/traces")

protocolish = st.text(alphabet=st.sampled_from(list("()  ()HJSeGYRACFPLnaxpol0123456789.-+enaif\t\n")) , max_size=300)
any_text = st.text(max_size=200)


@pytest.fixture(autouse=True)
def _quiet_logs(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.CRITICAL, logger="agent.protocol")


def _check(text: str) -> None:
    try:
        p = parse_perception(text)
    except ProtocolError:
        return
    assert isinstance(p, Perception)


def _mutate(data: st.DataObject, text: str) -> str:
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(["delete", "insert", "flip", "truncate"]))
        i = data.draw(st.integers(0, max(len(text) - 1, 0)))
        if op == "delete":
            text = text[:i] + text[i + data.draw(st.integers(1, 8)) :]
        elif op == "insert":
            text = text[:i] + data.draw(st.text(alphabet="() -.0123456789nanxP", min_size=1, max_size=5)) + text[i:]
        elif op == "flip":
            text = text[:i] + data.draw(st.characters()) + text[i + 1 :]
        else:
            text = text[:i]
    return text


@SETTINGS
@given(any_text)
def test_random_text(text: str) -> None:
    _check(text)


@SETTINGS
@given(protocolish)
def test_random_protocol_like_text(text: str) -> None:
    _check(text)


@SETTINGS
@given(st.data())
def test_mutated_real_messages(data: st.DataObject) -> None:
    text = _mutate(data, data.draw(st.sampled_from(MESSAGES)))
    _check(text)


@SETTINGS
@given(st.data())
def test_fast_path_agrees_with_tree_parser(data: st.DataObject) -> None:
    text = _mutate(data, data.draw(st.sampled_from(MESSAGES)))
    fast = parse_canonical(text)
    if fast is not None:
        assert repr(fast) == repr(parse_perception_tree(text))


@SETTINGS
@given(any_text)
def test_command_parsers_never_crash(text: str) -> None:
    for parse in (parse_agent_commands, parse_trainer_commands):
        try:
            assert isinstance(parse(text), list)
        except ProtocolError:
            pass


def _reference_parse(text: str) -> list:
    """Character-by-character S-expression parser (slow, obviously correct)."""
    stack: list[list] = [[]]
    atom = ""
    for ch in text + " ":
        if ch in "()" or ch.isspace():
            if atom:
                stack[-1].append(atom)
                atom = ""
            if ch == "(":
                stack.append([])
            elif ch == ")":
                if len(stack) == 1:
                    raise ProtocolError("unbalanced")
                done = stack.pop()
                stack[-1].append(done)
        else:
            atom += ch
    if len(stack) != 1:
        raise ProtocolError("truncated")
    return stack[0]


@SETTINGS
@given(st.one_of(any_text, protocolish))
def test_sexp_parser_matches_reference(text: str) -> None:
    try:
        expected = _reference_parse(text)
    except ProtocolError:
        with pytest.raises(ProtocolError):
            sexp.parse(text)
        return
    assert sexp.parse(text) == expected
    assert sexp.parse(sexp.dumps_all([e for e in expected if isinstance(e, list)])) == [e for e in expected if isinstance(e, list)]


def test_regex_whitespace_is_str_whitespace() -> None:
    """The fast path's atoms (regex ``\\s``) split exactly where ``str.split`` does."""
    every = "".join(map(chr, range(sys.maxunicode + 1)))
    assert set(re.findall(r"\s", every)) == {c for c in every if c.isspace()}


def test_deeply_nested_input_is_handled() -> None:
    text = "(time (now 1.00))" + "(x" * 5000 + ")" * 5000
    p = parse_perception(text)
    assert len(p.unknown) == 1
