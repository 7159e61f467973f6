"""Fast path for perception text laid out exactly as the real server writes it.

One anchored regex per predicate / ``See`` element, applied left to right: no token list,
no tree. ``parse_canonical`` returns ``None`` as soon as anything deviates from the
canonical layout (extra spaces, unknown predicates, a number that does not convert, ...);
the caller then uses the general tree parser, which also does the logging. Whatever this
path accepts it must turn into the same ``Perception`` as the tree parser (tested).
"""

from __future__ import annotations

import re

from agent.perception import ForceReading, GameState, Hear, Perception, SeenPlayer, Vision

_A = r"([^\s()]+)"  # one atom, captured
_N = r"[^\s()]+"  # one atom
_P = rf"\(pol {_A} {_A} {_A}\)"

_TIME = re.compile(rf"\(time \(now {_A}\)\)")
_GS = re.compile(rf"\(GS((?: \((?:unum|team|sl|sr|t|pm) {_N}\))*)\)")
_GS_ITEM = re.compile(rf" \(([a-z]+) ({_N})\)")
_HEAR = re.compile(rf"\(hear {_A} {_A} {_A} {_A}\)")
_GYR = re.compile(rf"\(GYR \(n torso\) \(rt {_A} {_A} {_A}\)\)")
_ACC = re.compile(rf"\(ACC \(n torso\) \(a {_A} {_A} {_A}\)\)")
_FRP = re.compile(rf"\(FRP \(n {_A}\) \(c {_A} {_A} {_A}\) \(f {_A} {_A} {_A}\)\)")
_SEE = re.compile(r"\(See")
# runs of equal elements are matched whole, then taken apart with str.replace/split (C speed)
_HJ_RUN = re.compile(rf"(?:\(HJ \(n {_N}\) \(ax {_N}\)\))+")
_OBJ_RUN = re.compile(rf"(?: \((?!(?:P|L|mypos|myorien|ballpos) ){_N} \(pol {_N} {_N} {_N}\)\))+")
_LINE_RUN = re.compile(rf"(?: \(L \(pol {_N} {_N} {_N}\) \(pol {_N} {_N} {_N}\)\))+")
_PLAYER = re.compile(rf" \(P \(team {_A}\) \(id {_A}\)((?: \({_N} \(pol {_N} {_N} {_N}\)\))*)\)")
_PART = re.compile(rf" \({_A} {_P}\)")
_MYPOS = re.compile(rf" \(mypos {_A} {_A} {_A}\)")
_MYORIEN = re.compile(rf" \(myorien {_A}\)")
_BALLPOS = re.compile(rf" \(ballpos {_A} {_A} {_A}\)")

GS_BASE_LAYOUT = ("sl", "sr", "t", "pm")


def _see(text: str, pos: int) -> tuple[Vision, int] | None:
    """``See`` starting at ``pos``; returns the vision and the end position."""
    v = Vision()
    objects = v.objects
    objects_at: int | None = None
    while True:
        c = text[pos : pos + 3]
        if c == " (L":
            m = _LINE_RUN.match(text, pos)
            if m is None:
                return None
            nums = m[0].replace(" (L (pol ", " ").replace(") (pol ", " ").replace("))", " ").split()
            it = iter(list(map(float, nums)))
            ends = list(zip(it, it, it))
            v.lines += zip(ends[0::2], ends[1::2])
        elif c == " (P":
            m = _PLAYER.match(text, pos)
            if m is None:
                return None
            parts = {}
            for name, d, h, e in _PART.findall(m[3]):
                if name == "team" or name == "id":
                    return None
                parts[name] = (float(d), float(h), float(e))
            v.players.append(SeenPlayer(m[1], int(m[2]), parts))
        elif c[:2] == " (":
            if text.startswith(" (mypos ", pos):
                m = _MYPOS.match(text, pos)
                if m is None:
                    return None
                v.mypos_m = (float(m[1]), float(m[2]), float(m[3]))
            elif text.startswith(" (myorien ", pos):
                m = _MYORIEN.match(text, pos)
                if m is None:
                    return None
                v.myorien_deg = float(m[1])
            elif text.startswith(" (ballpos ", pos):
                m = _BALLPOS.match(text, pos)
                if m is None:
                    return None
                v.ballpos_m = (float(m[1]), float(m[2]), float(m[3]))
            else:
                m = _OBJ_RUN.match(text, pos)
                if m is None:
                    return None
                toks = m[0].replace(" (pol ", " ").replace("))", " ").replace(" (", " ").split()
                it = iter(toks)
                for name, d, h, e in zip(it, it, it, it):
                    objects[name] = (float(d), float(h), float(e))
                if objects_at is None:
                    objects_at = len(v.players)
        elif c[:1] == ")":
            break
        else:
            return None
        pos = m.end()
    if objects_at:
        v.players_first = True
        if objects_at < len(v.players):
            v.objects_position = objects_at
    return v, pos + 1


def _gs(body: str) -> GameState | None:
    vals = dict(_GS_ITEM.findall(body))
    tags = tuple(t for t, _ in _GS_ITEM.findall(body))
    if len(vals) != len(tags):
        return None  # a repeated tag: let the general parser decide
    gs = game_state_from(vals)
    if tags != standard_gs_layout(gs):
        gs.layout = tags
    return gs


def game_state_from(vals: dict[str, str]) -> GameState:
    """A ``GameState`` from GS tag -> value text (absent tags: 0, "" or None)."""
    return GameState(
        score_left=int(vals.get("sl", 0)),
        score_right=int(vals.get("sr", 0)),
        game_time_s=float(vals.get("t", 0.0)),
        play_mode=vals.get("pm", ""),
        unum=int(vals["unum"]) if "unum" in vals else None,
        team=vals.get("team"),
    )


def standard_gs_layout(gs: GameState) -> tuple[str, ...]:
    """The tag order the real server writes for ``gs`` (``unum``/``team`` first when set)."""
    head = (("unum",) if gs.unum is not None else ()) + (("team",) if gs.team is not None else ())
    return head + GS_BASE_LAYOUT


def parse_canonical(text: str) -> Perception | None:
    """Parse canonical server text, or ``None`` when the general parser must handle it."""
    try:
        return _parse(text)
    except ValueError:  # a number that does not convert
        return None


def _parse(text: str) -> Perception | None:
    m = _TIME.match(text)
    if m is None:
        return None
    p = Perception(time_s=float(m[1]))
    joints = p.joints_deg
    forces = p.forces
    pos = m.end()
    end = len(text)
    hj_run = _HJ_RUN.match
    while pos < end:
        c = text[pos + 1 : pos + 3]
        if c == "HJ":
            m = hj_run(text, pos)
            if m is None:
                return None
            toks = m[0].replace("(HJ (n ", " ").replace(") (ax ", " ").replace("))", " ").split()
            joints.update(zip(toks[0::2], map(float, toks[1::2])))
        elif c == "FR":
            m = _FRP.match(text, pos)
            if m is None:
                return None
            forces[m[1]] = ForceReading(
                (float(m[2]), float(m[3]), float(m[4])), (float(m[5]), float(m[6]), float(m[7]))
            )
        elif c == "Se":
            if _SEE.match(text, pos) is None:
                return None
            r = _see(text, pos + 4)
            if r is None:
                return None
            p.vision, pos = r
            continue
        elif c == "GY":
            m = _GYR.match(text, pos)
            if m is None:
                return None
            p.gyro_dps = (float(m[1]), float(m[2]), float(m[3]))
        elif c == "AC":
            m = _ACC.match(text, pos)
            if m is None:
                return None
            p.acc_mps2 = (float(m[1]), float(m[2]), float(m[3]))
        elif c == "GS":
            m = _GS.match(text, pos)
            if m is None:
                return None
            gs = _gs(m[1])
            if gs is None:
                return None
            p.game_state = gs
        elif c == "he":
            m = _HEAR.match(text, pos)
            if m is None:
                return None
            d = m[3]
            p.hear.append(Hear(m[1], float(m[2]), None if d == "self" else float(d), m[4]))
        elif c == "ti":
            m = _TIME.match(text, pos)
            if m is None:
                return None
            p.time_s = float(m[1])
        else:
            return None
        pos = m.end()
    return p
