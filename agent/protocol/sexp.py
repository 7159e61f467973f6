"""S-expressions as the SimSpark servers write them.

A message is a concatenation of top-level lists ``(name arg ...)(name ...)``; atoms are runs
of characters other than whitespace and parentheses (no quoting, no escapes: the servers
write message text such as ``say`` payloads raw). ``parse`` returns the top-level elements
as nested Python lists of ``str`` atoms; numbers stay text so callers convert exactly once.

Speed: tokenising by ``str.replace``/``str.split`` runs in C; the tree builder is one
tight loop (about 50 us for the largest 2.2 KB vision message on one core).
"""

from __future__ import annotations

from typing import Union

from agent.protocol.errors import ProtocolError

SExp = Union[str, list["SExp"]]


class SExpError(ProtocolError):
    """Unbalanced parentheses (a truncated message or a stray ``)``)."""


def tokenize(text: str) -> list[str]:
    """Split into ``(``, ``)`` and atoms."""
    return text.replace("(", " ( ").replace(")", " ) ").split()


def parse(text: str) -> list[SExp]:
    """Parse concatenated S-expressions; top-level atoms are returned as ``str``.

    Raises ``SExpError`` for unbalanced parentheses.
    """
    top: list[SExp] = []
    cur = top
    stack: list[list[SExp]] = []
    push = stack.append
    pop = stack.pop
    for tok in text.replace("(", " ( ").replace(")", " ) ").split():
        if tok == "(":
            push(cur)
            new: list[SExp] = []
            cur.append(new)
            cur = new
        elif tok == ")":
            if not stack:
                raise SExpError("unbalanced ')'")
            cur = pop()
        else:
            cur.append(tok)
    if stack:
        raise SExpError(f"truncated: {len(stack)} list(s) not closed")
    return top


def dumps(expr: SExp) -> str:
    """One expression back to text, single spaces between elements (iterative: any depth)."""
    if isinstance(expr, str):
        return expr
    out: list[str] = []
    # stack of (list, next index); emits "(" on entry, ")" on exit
    stack: list[tuple[list[SExp], int]] = [(expr, 0)]
    out.append("(")
    while stack:
        lst, i = stack.pop()
        if i >= len(lst):
            out.append(")")
            continue
        if i > 0:
            out.append(" ")
        stack.append((lst, i + 1))
        item = lst[i]
        if isinstance(item, str):
            out.append(item)
        else:
            out.append("(")
            stack.append((item, 0))
    return "".join(out)


def dumps_all(exprs: list[SExp]) -> str:
    """Top-level expressions back to text without separators (the servers' layout)."""
    return "".join(dumps(e) for e in exprs)
