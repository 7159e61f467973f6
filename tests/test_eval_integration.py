"""agent-eval end to end: a real ONNX policy through the batched simulator, and the TCP path."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("onnx")

from behaviors.keyframe import SPRINT_START_POSE  # noqa: E402
from behaviors.learned import STOP_POSE  # noqa: E402
from evaluation import metrics as M  # noqa: E402
from evaluation.embedded import SprintProtocol, run_sprint_batch, run_stop_batch  # noqa: E402
from evaluation.policy import load_batch_policy  # noqa: E402
from evaluation.synthetic import policy_metadata, write_pose_policy  # noqa: E402


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    from agent.policy.onnx_policy import write_random_policy

    d = tmp_path_factory.mktemp("models")
    return {
        "random": write_random_policy(d / "random_sprint.onnx", policy_metadata("sprint"), seed=3),
        "hold": write_pose_policy(d / "hold_sprint.onnx", "sprint", SPRINT_START_POSE),
        "stop": write_pose_policy(d / "hold_stop.onnx", "stop", STOP_POSE),
    }


def test_random_policy_episodes_end_by_the_fall_rule(models):
    eps = run_sprint_batch(load_batch_policy(models["random"], "sprint"), 3, 0, SprintProtocol.paper(3.0))
    assert len(eps) == 3
    for e in eps:
        assert e.t_s[0] == 0.0 and np.allclose(np.diff(e.t_s), 0.02)
        assert e.xyz_m[0, 0] == pytest.approx(-14.0, abs=1e-6)
        fallen = M.is_fallen(e.xyz_m[:, 2], e.up_z)
        if e.fell:  # the episode ends at the first fallen sample
            assert fallen[-1] and not fallen[:-1].any()
        else:
            assert e.t_s[-1] == pytest.approx(3.0) and not fallen.any()


def test_standing_policy_runs_to_the_time_limit_and_scores_zero(models):
    eps = run_sprint_batch(load_batch_policy(models["hold"], "sprint"), 2, 0, SprintProtocol.magma())
    for e in eps:
        assert not e.fell and e.end_reason == "time"
        assert e.xyz_m[0, 0] == pytest.approx(-13.5, abs=1e-6)
        r = M.magma_speed(e.t_s, e.xyz_m[:, 0], M.is_fallen(e.xyz_m[:, 2], e.up_z))
        assert r.complete and r.speed_mps == 0.0 and r.start_time_s == pytest.approx(4.02)
        # standing: on the ground except the first cycles (placed 2 mm above it)
        assert not (~e.feet_contact[5:].any(axis=1)).any() and M.flight_fraction(e.feet_contact) < 0.01


def test_stop_batch_hands_over_after_the_extent(models):
    sprint, stop = load_batch_policy(models["hold"], "sprint"), load_batch_policy(models["stop"], "stop")
    eps = run_stop_batch(sprint, stop, 2, 0, 0.42, time_limit_s=1.2)
    for e in eps:
        assert e.handover == 21  # 7 policy steps of 3 cycles
        assert e.t_s[-1] - e.t_s[e.handover] == pytest.approx(1.2) or e.success or e.fell


def test_cli_sprint_and_stop_json_and_plots(models, tmp_path, capsys):
    from evaluation.cli import main

    rc = main(["sprint", "--model", str(models["random"]), "--episodes", "2", "--magma-episodes", "2", "--workers", "1",
               "--max-time-s", "2", "--json", "--plots", str(tmp_path), "--no-progress"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("episodes", "falls", "magma_speed_mps", "magma_speed_sd_mps", "speed_28m_mps", "heading_dev_mean_deg",
                "heading_dev_sd_deg", "flight_fraction", "fig3", "trace"):
        assert key in res
    assert res["episodes"] == 2 and (tmp_path / "fig4a_episode_speed.png").is_file()
    import mujoco

    assert res["mujoco"] == mujoco.__version__  # results differ between engine versions: record which one
    assert (tmp_path / "fig3_start_line_speed.png").is_file() == (res["finished"] > 0)  # Fig. 3 needs a finished run
    rc = main(["stop", "--sprint-model", str(models["hold"]), "--stop-model", str(models["stop"]), "--episodes-per-extent", "2",
               "--extents", "0.42,0.48", "--workers", "1", "--json", "--plots", str(tmp_path), "--no-progress"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["episodes"] == 4 and [r["extent_s"] for r in res["extents"]] == [0.42, 0.48]
    assert res["mujoco"] == mujoco.__version__
    for key in ("max_speed_mps", "max_speed_sd_mps", "stop_distance_m", "stop_distance_sd_m", "rotation_deg", "rotation_sd_deg", "falls"):
        assert key in res["extents"][0]
    for r in res["extents"]:  # falls after the hand-over, each with a time and a side; the rest fell sprinting
        assert len(r["fall_times_s"]) == sum(r["fall_sides"].values()) == r["falls"] - r["sprint_falls"]
    assert res["sprint_falls"] == sum(r["sprint_falls"] for r in res["extents"])
    assert (tmp_path / "fig5_stop_sweep.png").is_file()


def test_cli_rejects_a_stop_model_as_sprint(models, capsys):
    from evaluation.cli import main

    assert main(["sprint", "--model", str(models["stop"]), "--episodes", "1", "--no-progress"]) == 1


def test_cli_output_into_a_closed_pipe_keeps_the_result_and_exits_quietly(models, tmp_path):
    """``agent-eval ... | head -1`` must not end in a BrokenPipeError traceback; --out is written first."""
    import subprocess
    import sys

    out = tmp_path / "r.json"
    cmd = [sys.executable, "-m", "evaluation.cli", "sprint", "--model", str(models["random"]), "--episodes", "1",
           "--magma-episodes", "1", "--workers", "1", "--max-time-s", "1", "--json", "--no-progress", "--out", str(out)]
    r, w = os.pipe()
    os.close(r)  # the reader is gone before the result is printed
    proc = subprocess.run(cmd, stdout=w, stderr=subprocess.PIPE, text=True, timeout=120)
    os.close(w)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr
    assert json.loads(out.read_text())["episodes"] == 1


def test_external_server_path_uses_mypos(models):
    from evaluation.external import evaluate_sprint_external
    from simulator.server import start_server

    handle = start_server(vision_cheats=True, sync=True)
    try:
        res = evaluate_sprint_external(str(models["hold"]), "127.0.0.1", handle.agent_port, handle.monitor_port,
                                       episodes=2, magma_episodes=0, max_time_s=1.0, progress=False)
    finally:
        handle.stop()
    assert res["position_source"] == "server_mypos"
    assert res["episodes"] == 2 and res["falls"] == 0
    tr = res["trace"]
    assert tr is not None and abs(tr["x_m"][0] - (-14.0)) < 0.15  # torso from mypos minus the head offset


def test_randomized_episodes_differ_from_the_official_start(models):
    from training.config import RandomizationConfig

    policy = load_batch_policy(models["hold"], "sprint")
    plain = run_sprint_batch(policy, 3, 0, SprintProtocol.paper(0.3))
    turned = run_sprint_batch(policy, 3, 0, SprintProtocol.paper(0.3), RandomizationConfig(heading_deg=10.0, beam_noise=True))
    assert max(abs(e.yaw_deg[0]) for e in plain) < 0.5
    yaw0 = np.array([e.yaw_deg[0] for e in turned])
    assert (np.abs(yaw0) > 0.5).any() and (np.abs(yaw0) <= 20.0 + 1e-6).all()  # heading +-10 plus beam noise +-10
    assert not np.allclose([e.xyz_m[0, :2] for e in turned], [e.xyz_m[0, :2] for e in plain], atol=1e-3)


def test_randomize_reaches_the_worker_processes(models):
    from evaluation.parallel import run_parallel
    from evaluation.tasks import SprintTask, run_task

    tasks = [SprintTask(str(models["hold"]), "paper", 2, 0, 0.3, randomize=r) for r in ((), (("heading_deg", 30.0),))]
    out = {bool(o["task"].randomize): o["episodes"] for o in run_parallel(run_task, tasks, 2, False, 0)}
    # the per-episode metrics computed in the workers differ only if the workers applied it
    assert [e["heading_dev_deg"] for e in out[False]] != [e["heading_dev_deg"] for e in out[True]]


def test_cli_randomize_is_recorded_and_checked(models, capsys):
    from evaluation.cli import main

    rc = main(["sprint", "--model", str(models["hold"]), "--episodes", "1", "--magma-episodes", "0", "--workers", "1",
               "--max-time-s", "0.2", "--randomize", '{"mass_scale": 0.05}', "--json", "--no-progress"])
    assert rc == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["randomization"] == {"mass_scale": 0.05}
    assert main(["sprint", "--model", str(models["hold"]), "--episodes", "1", "--randomize", '{"mass": 1}', "--no-progress"]) == 1
    assert main(["sprint", "--model", str(models["hold"]), "--episodes", "1", "--randomize", "[1]", "--no-progress"]) == 1


def test_stop_batch_records_the_world_models_lean_at_the_hand_over():
    """The shipped sprint leans forward when it runs: the world model's forward lean at the
    hand-over (what a match agent knows) agrees with the ground-truth torso tilt."""
    from agent.paths import models_dir

    d = models_dir()
    sprint = load_batch_policy(d / "sprint_type0.onnx", "sprint")
    stop = load_batch_policy(d / "stop_type0.onnx", "stop")
    eps = run_stop_batch(sprint, stop, 3, 0, 1.5, time_limit_s=0.3)
    for e in eps:
        tilt_deg = float(np.degrees(np.arccos(e.up_z[e.handover])))
        assert e.handover_obs is not None and e.handover_obs.shape == (stop.metadata.obs_dim,)
        assert e.handover_lean_deg > 5.0
        assert e.handover_lean_deg == pytest.approx(tilt_deg, abs=4.0)


def test_gated_stop_takes_each_robots_first_open_hand_over():
    """The lean gate, on the shipped pair: never open -> every robot hands over ``gate_max_steps``
    late, i.e. exactly the ungated episodes of the later extent (same seeds); always open -> the
    ungated result."""
    from evaluation.evaluate import evaluate_stop

    args = dict(sprint_model="models/sprint_type0.onnx", stop_model="models/stop_type0.onnx", episodes_per_extent=2, workers=1,
                progress=False, model_gate=False)  # plain = at the extent, whatever the shipped stop records
    plain = evaluate_stop(extents_s=[0.42], **args)
    late = evaluate_stop(extents_s=[0.54], **args)
    shut = evaluate_stop(extents_s=[0.42], gate_lean_deg=-90.0, gate_max_steps=2, **args)
    wide = evaluate_stop(extents_s=[0.42], gate_lean_deg=90.0, gate_max_steps=2, **args)
    pushed = evaluate_stop(extents_s=[0.42], gate_lean_deg=90.0, gate_max_steps=2, gate_acc_y_mps2=-1e3, **args)  # acc never low
    assert shut["gate"] == {"lean_deg": -90.0, "max_steps": 2, "acc_y_mps2": None} and "gate" not in plain
    assert shut["extents"][0]["gate_delay_s"] == pytest.approx(0.12) and wide["extents"][0]["gate_delay_s"] == 0.0
    for gated, ref in ((shut, late), (wide, plain), (pushed, late)):
        for key in ("falls", "stop_distance_m", "rotation_deg", "max_speed_mps", "handover_tilt_deg"):
            assert gated["extents"][0][key] == pytest.approx(ref["extents"][0][key]), key
    assert plain["extents"][0]["max_speed_mps"] != pytest.approx(late["extents"][0]["max_speed_mps"])  # the phases differ
    with pytest.raises(ValueError, match="gate_max_steps"):
        evaluate_stop(extents_s=[0.42], gate_lean_deg=10.0, gate_max_steps=-1, **args)
    # an extent between policy steps: StopEnv hands over at rint(0.45 / 0.06) = 8 steps, the gate's last phase 2 steps on
    odd = evaluate_stop(extents_s=[0.45], gate_lean_deg=-90.0, gate_max_steps=2, **args)
    ten = evaluate_stop(extents_s=[0.60], **args)
    assert odd["extents"][0]["stop_distance_m"] == pytest.approx(ten["extents"][0]["stop_distance_m"])


def test_stop_evaluation_uses_the_gate_stored_with_the_stop_model(tmp_path):
    import shutil

    from agent.policy.onnx_policy import update_metadata
    from evaluation.evaluate import evaluate_stop

    stop = tmp_path / "stop_type0.onnx"
    shutil.copy("models/stop_type0.onnx", stop)
    update_metadata(stop, handover_gate_lean_deg=-90.0, handover_gate_acc_y_mps2=None)  # never open: one step late
    args = dict(sprint_model="models/sprint_type0.onnx", extents_s=[0.42], episodes_per_extent=2, workers=1, progress=False,
                gate_max_steps=1)
    stored = evaluate_stop(stop_model=str(stop), **args)
    explicit = evaluate_stop(stop_model="models/stop_type0.onnx", gate_lean_deg=-90.0, **args)  # overrides the shipped gate
    off = evaluate_stop(stop_model=str(stop), model_gate=False, **args)
    assert stored["gate"] == explicit["gate"] == {"lean_deg": -90.0, "max_steps": 1, "acc_y_mps2": None} and "gate" not in off
    assert stored["extents"][0]["stop_distance_m"] == pytest.approx(explicit["extents"][0]["stop_distance_m"])
    assert stored["extents"][0]["gate_delay_s"] == pytest.approx(0.06)


def test_stop_keeps_each_episodes_metrics_on_request():
    """``keep_episodes``: the row's episodes themselves (what ``benchmarks/stop_fall_states.py``
    reads), counted as the row counts them, each with its batch's seed; off, the row is as before."""
    from evaluation.evaluate import evaluate_stop, json_safe

    args = dict(sprint_model="models/sprint_type0.onnx", stop_model="models/stop_type0.onnx", extents_s=[0.42],
                episodes_per_extent=3, workers=1, seed=5, progress=False, model_gate=False)
    kept = evaluate_stop(keep_episodes=True, **args)["extents"][0]
    plain = evaluate_stop(**args)["extents"][0]
    eps = kept.pop("episode_metrics")
    assert "episode_metrics" not in plain and json_safe(kept) == json_safe(plain)  # NaN-safe
    assert len(eps) == plain["episodes"] == 3 and [m["batch_seed"] for m in eps] == [5, 5, 5]
    assert sum(m["fell"] for m in eps) == plain["falls"]


def test_keyframe_start_episodes_begin_at_the_handover(models):
    """``start_mode="keyframe"``: the robots are placed standing and crouched by the runtime's
    sprint_pose behaviour; the episode starts when the policy takes over, crouched at rest."""
    policy = load_batch_policy(models["hold"], "sprint")
    placed = run_sprint_batch(policy, 2, 0, SprintProtocol.magma())
    crouched = run_sprint_batch(policy, 2, 0, SprintProtocol.magma(), start_mode="keyframe")
    for p, k in zip(placed, crouched):
        assert k.t_s[0] == 0.0 and np.allclose(np.diff(k.t_s), 0.02) and not k.early_handover
        # the crouch ends in the placed start pose: torso height within 1 cm of the placed robot's,
        # well below the standing zero pose it began in
        assert k.xyz_m[0, 2] == pytest.approx(p.xyz_m[5, 2], abs=0.01)
        assert k.xyz_m[0, 0] == pytest.approx(-13.5, abs=0.05)
        r = M.magma_speed(k.t_s, k.xyz_m[:, 0], M.is_fallen(k.xyz_m[:, 2], k.up_z))
        assert not k.fell and r.complete and r.start_time_s == pytest.approx(4.02)  # the clock from the hand-over


def test_cli_start_mode_is_recorded(models, capsys):
    from evaluation.cli import main

    assert main(["sprint", "--model", str(models["hold"]), "--episodes", "2", "--magma-episodes", "0", "--max-time-s", "0.3",
                 "--workers", "0", "--start", "keyframe", "--json", "--no-progress"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["start_mode"] == "keyframe" and res["early_handovers"] == 0 and res["episodes"] == 2


def test_step_log_pairs_each_observation_with_its_action_and_the_ground_truth(models):
    """``keep_steps``: one row per policy step (every 3rd sample), the recorded torso rotation is
    the one the fall rule reads, and the calibration error is the robot's own."""
    from agent.observation import observation_size
    from agent.robot import nao

    eps = run_sprint_batch(load_batch_policy(models["random"], "sprint"), 3, 0, SprintProtocol.paper(3.0), keep_steps=True)
    for e in eps:
        s = e.steps
        assert np.array_equal(s.sample, np.arange(s.sample.size) * 3) and s.sample[-1] <= e.t_s.size - 1
        assert s.obs.shape == (s.sample.size, observation_size(nao(0))) and s.action.shape == (s.sample.size, 20)
        assert np.all(np.abs(s.action) <= 1.0)
        assert s.torso_rot.shape == (e.t_s.size, 3, 3) and np.allclose(s.torso_rot[:, 2, 2], e.up_z)
        assert np.all(np.abs(s.cal_offset_m) <= 0.005) and np.abs(s.cal_offset_m).max() > 0
        # placed at the start: the world model knows where it is to within vision's noise
        assert np.linalg.norm(s.est_xy_m[1] - e.xyz_m[3, :2]) < 0.3
    assert len({tuple(e.steps.cal_offset_m) for e in eps}) == 3
    assert run_sprint_batch(load_batch_policy(models["random"], "sprint"), 1, 0, SprintProtocol.paper(0.5))[0].steps is None


def test_fall_traces_keep_each_falls_last_seconds_and_the_survivors_envelope(models):
    from evaluation.evaluate import evaluate_sprint
    from evaluation.fall_traces import ESTIMATE_ERRORS, FALL_WINDOW_S, first_deviations

    fell = evaluate_sprint(str(models["random"]), episodes=3, workers=0, max_time_s=3.0, magma_episodes=1,
                           progress=False, fall_traces=True)
    ft = fell["fall_traces"]
    assert len(ft["falls"]) == fell["falls"] + fell["magma_falls"] > 0
    assert ft["signal_names"][-4:] == list(ESTIMATE_ERRORS) and ft["signal_names"][2] == "orientation"
    for f in ft["falls"]:
        assert f["kind"] in ("paper", "magma") and f["direction"] in ("forward", "backward", "left", "right")
        assert f["t_s"][-1] == f["fall_time_s"] and f["t_s"][-1] - f["t_s"][0] <= FALL_WINDOW_S + 1e-9
        assert M.is_fallen(f["xyz_m"][-1][2], f["up_z"][-1]) and not M.is_fallen(f["xyz_m"][-2][2], f["up_z"][-2])
        assert len(f["signals"]) == len(f["action"]) == len(f["step_t_s"])
        assert len(f["signals"][0]) == len(ft["signal_names"])
    stood = evaluate_sprint(str(models["hold"]), episodes=2, workers=0, max_time_s=3.0, magma_episodes=0, progress=False,
                            fall_traces=True)["fall_traces"]
    env, names = stood["envelope"], stood["signal_names"]
    assert stood["falls"] == [] and len(stood["survivor_cal_offset_m"]) == 2
    assert env["n"] == 2 * 16  # two robots' steps at 2.04 .. 2.94 s (the last step, 3.0 s, ends the run)
    assert len(env["mean"]) == len(env["std"]) == len(names)
    # standing still: the world model's lean matches the truth to a few degrees
    for k in ("est_lean_fwd_err_deg", "est_lean_right_err_deg"):
        assert abs(env["mean"][names.index(k)]) < 3.0
    # a fall trace built on that envelope: one signal 10 SD off at the 3rd step from the end, the rest at the mean
    j = names.index("orientation")  # vision noise moves it even standing still (a still gyro reads exactly 0)
    sig = np.tile(env["mean"], (5, 1))
    sig[2:, j] += 10 * env["std"][j]
    fall = {"signals": sig.tolist(), "step_t_s": [2.0, 2.06, 2.12, 2.18, 2.24], "fall_time_s": 2.26}
    assert first_deviations(fall, env, names) == [("orientation", 0.14, 10.0)]
    assert first_deviations(fall, env, names, z_min=11.0) == []
    assert first_deviations(fall, env, names, steady_from_s=2.15) == [("orientation", 0.08, 10.0)]
    assert first_deviations(fall, env, names, steady_from_s=3.0) == []  # the start is not steady running


def test_cli_fall_traces_are_embedded_only(models, caplog):
    from evaluation.cli import main

    assert main(["sprint", "--model", str(models["hold"]), "--host", "127.0.0.1", "--fall-traces", "--no-progress"]) == 1
    assert "--fall-traces applies to the embedded simulator only" in caplog.text
