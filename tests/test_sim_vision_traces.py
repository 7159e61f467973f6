"""simulator.vision against real rcssserver3d recordings (traces with vision cheats).

The head pose is rebuilt from ``mypos`` (head centre), ``myorien`` (heading of the head's
forward axis), hj1/hj2 and the torso tilt estimated from the accelerometer; the noiseless
prediction must match the recorded See within the server's noise (σ_h 0.148°, σ_v 0.1225°,
σ_d 0.0965 %) plus 2-decimal rounding of mypos/myorien.
"""

from __future__ import annotations

import json
import logging
import re

import numpy as np
import pytest

from agent.paths import traces_dir
from simulator import vision
from simulator.field import LANDMARK_NAMES, BALL_RADIUS_M

TRACES = traces_dir()
_F = r"[-\d.]+"


def _parse(text: str) -> dict:
    """Minimal regex reader of the parts of a perception these tests need."""
    try:  # prefer the project's codec when it exists
        from agent.protocol.perception_codec import parse_perception  # type: ignore

        p = parse_perception(text)
        v = p.vision
        if v is not None and v.mypos_m is not None:
            return {
                "objects": dict(v.objects),
                "lines": np.array(v.lines, float).reshape(-1, 2, 3),
                "mypos": np.array(v.mypos_m, float),
                "myorien": float(v.myorien_deg),
                "hj": dict(p.joints_deg),
                "acc": np.array(p.acc_mps2, float),
                "gyr": np.array(p.gyro_dps, float),
            }
    except Exception:  # noqa: BLE001 - codec absent or different: fall back to the regex reader
        pass
    see = re.search(r"\(See (.*?)\)\(HJ \(n raj1", text).group(1)
    objects = {
        m[0]: tuple(map(float, m[1:]))
        for m in re.findall(rf"\((G\d[LR]|F\d[LR]|B) \(pol ({_F}) ({_F}) ({_F})\)\)", see)
    }
    lines = re.findall(rf"\(L \(pol ({_F}) ({_F}) ({_F})\) \(pol ({_F}) ({_F}) ({_F})\)\)", see)
    return {
        "objects": objects,
        "lines": np.array(lines, float).reshape(-1, 2, 3),
        "mypos": np.array(re.search(rf"mypos ({_F}) ({_F}) ({_F})", see).groups(), float),
        "myorien": float(re.search(rf"myorien ({_F})", see).group(1)),
        "hj": {k: float(v) for k, v in re.findall(rf"\(HJ \(n (\w+)\) \(ax ({_F})\)\)", text)},
        "acc": np.array(re.search(rf"ACC \(n torso\) \(a ({_F}) ({_F}) ({_F})\)", text).groups(), float),
        "gyr": np.array(re.search(rf"GYR \(n torso\) \(rt ({_F}) ({_F}) ({_F})\)", text).groups(), float),
    }


def _rot(axis: int, a_rad: float) -> np.ndarray:
    c, s = np.cos(a_rad), np.sin(a_rad)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def head_pose(m: dict) -> tuple[np.ndarray, np.ndarray]:
    """World-from-head rotation: heading from myorien, tilt from ACC, then hj1 (z) and hj2 (x)."""
    ax, ay, az = m["acc"]
    g = float(np.linalg.norm(m["acc"]))
    pitch, roll = np.arcsin(np.clip(ay / g, -1, 1)), np.arctan2(-ax, az)
    r0 = _rot(0, pitch) @ _rot(1, roll) @ _rot(2, np.radians(m["hj"]["hj1"])) @ _rot(0, np.radians(m["hj"]["hj2"]))
    heading0 = np.degrees(np.arctan2(r0[1, 1], r0[0, 1]))
    return m["mypos"], _rot(2, np.radians(m["myorien"] - heading0)) @ r0


def _still_messages(name: str, limit: int) -> list[dict]:
    """Vision messages where the robot is at rest (ACC ≈ g unchanged, no rotation)."""
    out, prev_acc = [], None
    with open(TRACES / f"{name}.jsonl") as fh:
        next(fh)
        for line in fh:
            text = json.loads(line)["recv"]
            acc = np.array(re.search(rf"ACC \(n torso\) \(a ({_F}) ({_F}) ({_F})\)", text).groups(), float)
            steady = prev_acc is not None and np.abs(acc - prev_acc).max() < 0.03
            prev_acc = acc
            if "(See" not in text or not steady or abs(np.linalg.norm(acc) - 9.81) > 0.05:
                continue
            m = _parse(text)
            if np.abs(m["gyr"]).max() > 1.0:
                continue
            out.append(m)
            if len(out) >= limit:
                break
    return out


def _predict(m: dict) -> dict:
    pos, rot = head_pose(m)
    return vision.observe(
        pos[None], rot[None], np.array([[0.0, 0.0, BALL_RADIUS_M]]), np.random.default_rng(0), np.zeros((1, 3)), noise=False
    )


CASES = [("nao0_settle_s1", 30), ("nao0_crouch_s1", 30), ("nao0_turns", 60), ("nao0_look_h120", 60)]


@pytest.mark.skipif(not TRACES.is_dir(), reason="traces not available")
@pytest.mark.parametrize("name,limit", CASES)
def test_landmarks_and_lines_match_recordings(name: str, limit: int) -> None:
    msgs = _still_messages(name, limit)
    assert len(msgs) >= 20
    lm_res, line_res = [], []
    for m in msgs:
        o = _predict(m)
        rec = m["objects"]
        for j, n in enumerate(LANDMARK_NAMES):
            pred_seen = bool(o["landmark_seen"][0, j])
            if pred_seen != (n in rec):  # only allowed where noise can cross the cone border
                pol = o["landmark_pol"][0, j] if pred_seen else np.array(rec[n])
                assert max(abs(pol[1]), abs(pol[2])) > 59.4, (n, pol)
                continue
            if pred_seen:
                lm_res.append(np.array(rec[n]) - o["landmark_pol"][0, j])
        assert bool(o["ball_seen"][0]) == ("B" in rec)
        if "B" in rec:
            lm_res.append(np.array(rec["B"]) - o["ball_pol"][0])
        c = int(o["line_count"][0])
        assert c == len(m["lines"])
        line_res.append((m["lines"] - o["line_pol"][0, :c]).reshape(-1, 3))
    lm = np.array(lm_res)
    ln = np.concatenate(line_res)
    logging.getLogger(__name__).info(
        "%s: %d msgs, landmark rms d/h/v %s, line rms %s", name, len(msgs), np.sqrt((lm**2).mean(0)), np.sqrt((ln**2).mean(0))
    )
    d_rel = np.abs(lm[:, 0])  # absolute distance residual, m (landmarks are 3-35 m away)
    rms_lm, rms_ln = np.sqrt((lm**2).mean(0)), np.sqrt((ln**2).mean(0))
    # noise alone gives rms ≈ 0.15° (h), 0.12° (v); allow for pose reconstruction error
    assert rms_lm[1] < 0.25 and rms_lm[2] < 0.25, rms_lm
    assert np.abs(lm[:, 1:]).max() < 0.8
    assert d_rel.max() < 0.15
    assert abs(lm[:, 1].mean()) < 0.08 and abs(lm[:, 2].mean()) < 0.08
    assert rms_ln[1] < 0.3 and rms_ln[2] < 0.3, rms_ln
    assert np.percentile(np.abs(ln[:, 1:]), 99) < 0.8
