"""Team composition legality, the team plan, start.sh/kill.sh, and the CLI front end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from agent.cli import main
from agent.team import DEFAULT_TYPES, check_composition, composition_problems, plan_team

REPO = Path(__file__).resolve().parent.parent


def test_default_team_is_legal():
    assert composition_problems(DEFAULT_TYPES) == []


@pytest.mark.parametrize("types, problem", [
    ([0] * 8 + [1, 2, 3], "8 robots of type 0 > 7"),
    ([0] * 5 + [1] * 5 + [2], "10 robots in the two most used types > 9"),
    ([0] * 6 + [1] * 5, "2 robot types < 3"),
    ([0] * 12, "12 players > 11"),
    ([0, 1, 7], "unknown robot types [7]"),
])
def test_illegal_compositions_are_named(types, problem):
    problems = composition_problems(types)
    assert any(problem in p for p in problems), problems
    with pytest.raises(ValueError, match="illegal team"):
        check_composition(types)


def test_partial_team_must_be_completable():
    assert composition_problems([0] * 7) == []  # 4 free slots can still add two types
    assert composition_problems([0] * 5 + [1] * 4) == []
    assert composition_problems([0] * 6 + [1] * 4)  # 10 in the two most used types
    assert composition_problems([0, 0, 0], complete=True) == ["1 robot types < 3"]


def test_types_without_models_fall_back_with_a_warning(tmp_path):
    plans = plan_team(11, models_dir=tmp_path)
    assert [p.robot_type for p in plans] == list(DEFAULT_TYPES)
    assert all(p.behavior == "stand" and "has no model" in p.warning for p in plans)
    assert [p.unum for p in plans] == list(range(1, 12))


def test_team_dry_run_cli(capsys, tmp_path):
    assert main(["team", "--players", "4", "--types", "0,1,2,2", "--dry-run", "--models-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert sum(line.startswith("player ") for line in out.splitlines()) == 4
    assert main(["team", "--players", "8", "--types", "0,0,0,0,0,0,0,0", "--dry-run"]) == 2


def test_unknown_behaviour_is_a_clean_error(capsys):
    rc = main(["--behavior", "moonwalk", "--seconds", "0.1"])
    assert rc == 2 and "unknown behaviour 'moonwalk'" in capsys.readouterr().err


def test_models_dir_that_is_not_a_folder_is_a_clean_error(capsys, tmp_path):
    model = tmp_path / "sprint_type0.onnx"
    model.write_bytes(b"not a folder")
    for bad, why in ((model, "a file"), (tmp_path / "missing", "no such folder")):
        with pytest.raises(SystemExit) as e:
            main(["--behavior", "sprint", "--seconds", "0.1", "--models-dir", str(bad)])
        assert e.value.code == 2 and f"--models-dir {bad}: {why}" in capsys.readouterr().err


def test_start_and_kill_scripts_manage_only_their_pids(tmp_path):
    """start.sh against a port with no server: players start, fail to connect, kill.sh cleans up."""
    pid_file = REPO / "team.pids"
    if pid_file.exists():
        pytest.skip("a team is running from this checkout")
    bystander = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        r = subprocess.run([str(REPO / "start.sh"), "127.0.0.1", "1"], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        pids = [int(x) for x in pid_file.read_text().split()]
        assert len(pids) == 11 and bystander.pid not in pids
        r = subprocess.run([str(REPO / "kill.sh")], capture_output=True, text=True, timeout=30)
        assert r.returncode == 0 and not pid_file.exists()
        assert bystander.poll() is None  # untouched
    finally:
        bystander.kill()
        pid_file.unlink(missing_ok=True)


def test_embedded_run_prints_a_summary():
    pytest.importorskip("mujoco")
    proc = subprocess.run([sys.executable, "-m", "agent.cli", "--behavior", "sprint_pose", "--seconds", "2", "--json"],
                          capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout.strip().splitlines()[-1])
    assert s["cycles"] >= 50 and s["falls"] == 0 and s["missed_cycles"] == 0
    assert s["behaviors_run"][:2] == ["beam", "stand"] and "sprint_pose" in s["behaviors_run"]


def test_sim_seed_changes_the_embedded_simulators_noise():
    """``--sim-seed`` seeds the embedded simulator: another seed, another calibration offset and
    vision noise, so the world model's start estimate moves (check_pair's demos use seeds 0-9)."""
    pytest.importorskip("mujoco")
    starts = []
    for seed in ("0", "5"):
        proc = subprocess.run([sys.executable, "-m", "agent.cli", "--behavior", "sprint", "--seconds", "2",
                               "--sim-seed", seed, "--json"], capture_output=True, text=True, timeout=120, cwd=REPO)
        assert proc.returncode == 0, proc.stderr
        starts.append(json.loads(proc.stdout.strip().splitlines()[-1])["start_xy_m"])
    assert starts[0] is not None and starts[1] is not None
    assert abs(starts[0][0] - starts[1][0]) + abs(starts[0][1] - starts[1][1]) > 0.01, starts  # 0.05 m here


def test_sim_seed_must_be_a_count():
    with pytest.raises(SystemExit) as e:
        main(["--sim-seed", "-1"])
    assert e.value.code == 2


def test_sprint_stop_alias_runs_sprint_towards_the_target(tmp_path):
    """``--behavior sprint-stop --target X Y`` is the paper's a -> b: the sprint behaviour
    (with random-weight models here, so it falls) that hands over to stop near the target."""
    pytest.importorskip("mujoco")
    from agent.observation import OBS_LAYOUT_VERSION, observation_size
    from agent.policy.metadata import PolicyMetadata
    from agent.policy.onnx_policy import write_random_policy
    from agent.robot import nao

    robot = nao(0)
    for name in ("sprint", "stop"):
        meta = PolicyMetadata(behavior=name, robot_type=0, obs_layout_version=str(OBS_LAYOUT_VERSION),
                              obs_dim=observation_size(robot), act_dim=len(robot.body_joint_names),
                              joint_order=robot.body_joint_names)
        write_random_policy(tmp_path / f"{name}_type0.onnx", meta)
    proc = subprocess.run([sys.executable, "-m", "agent.cli", "--behavior", "sprint-stop", "--target", "-8", "0",
                           "--seconds", "6", "--json", "--models-dir", str(tmp_path)],
                          capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout.strip().splitlines()[-1])
    assert s["behavior"] == "sprint" and "sprint" in s["behaviors_run"]


def test_sprint_stop_with_the_shipped_models_stops_at_the_target_standing():
    """The shipped type-0 pair runs to (-4, 0) and stands there. Before the aim was held near the
    target (``aim_at_point``) the sprint turned into the last metre's drift and the stop fell in
    1 of 4 such runs (5/10 with type 4's fine-tuned pair)."""
    pytest.importorskip("mujoco")
    proc = subprocess.run([sys.executable, "-m", "agent.cli", "--behavior", "sprint-stop", "--target", "-4", "0",
                           "--seconds", "14", "--json"], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout.strip().splitlines()[-1])
    assert s["falls"] == 0 and s["behaviors_run"][-2:] == ["stop", "stand"], s["behaviors_run"]
    assert abs(s["end_xy_m"][0] - -4.0) < 1.0 and abs(s["end_xy_m"][1]) < 0.6, s["end_xy_m"]
    assert s["distance_m"] >= s["displacement_m"] - 0.05, s  # a path is never shorter than its chord


@pytest.mark.parametrize("argv, message", [
    (["--unum", "12"], "argument --unum: 12 is not a uniform number (0-11)"),
    (["--host", "127.0.0.1", "--port", "99999"], "argument --port: 99999 is not a TCP port (0-65535)"),
    (["team", "--port", "-1"], "argument --port: -1 is not a TCP port (0-65535)"),
])
def test_out_of_range_ports_and_uniform_numbers_are_usage_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2 and message in capsys.readouterr().err


def test_simulator_refuses_an_out_of_range_port(capsys):
    from simulator.cli import main as sim_main

    with pytest.raises(SystemExit) as e:
        sim_main(["--agent-port", "99999"])
    assert e.value.code == 2 and "argument --agent-port: 99999 is not a TCP port" in capsys.readouterr().err


@pytest.mark.parametrize("prog, argv, message", [
    ("agent", ["--robot-type", "9"], "argument --robot-type: 9 is not a NAO robot type (0-4)"),
    ("agent", ["--seconds", "-1"], "argument --seconds: -1 is not a duration in seconds"),
    ("agent", ["--behavior", "sprint-stop"], "--behavior sprint-stop needs --target X Y"),
    ("agent", ["--target", "100", "0"], "--target 100 0 is off the field (|x| <= 15 m, |y| <= 10 m)"),
    ("agent", ["team", "--types", "0,x,1", "--dry-run"], "argument --types: 'x' is not a NAO robot type"),
    ("agent", ["team", "--types", "0,1,5", "--dry-run"], "argument --types: 5 is not a NAO robot type (0-4)"),
    ("agent-train", ["sprint", "--out", "unused", "--robot-type", "9"], "argument --robot-type: 9 is not a NAO robot type (0-4)"),
    ("agent-train", ["sprint", "--out", "unused", "--envs", "0"], "argument --envs: 0 is not a positive integer (>= 1)"),
    ("agent-train", ["sprint", "--out", "unused", "--workers", "-1"], "argument --workers: -1 is not a non-negative integer (>= 0)"),
    ("agent-train", ["sprint", "--out", "unused", "--checkpoint-minutes", "nan"], "argument --checkpoint-minutes: 'nan' is not a finite number"),
    ("agent-train", ["sprint", "--out", "unused", "--checkpoint-minutes", "0"], "argument --checkpoint-minutes: 0 is not a positive number (> 0)"),
    ("agent-train", ["sprint", "--out", "unused", "--steps", "-5"], "argument --steps: -5 is not a non-negative integer (>= 0)"),
    ("agent-eval", ["sprint", "--model", "m.onnx", "--episodes", "0"], "argument --episodes: 0 is not a positive integer (>= 1)"),
    ("agent-eval", ["stop", "--sprint-model", "a", "--stop-model", "b", "--batch", "0"], "argument --batch: 0 is not a positive integer"),
    ("agent-sim", ["bench", "--robots", "0"], "argument --robots: 0 is not a positive integer (>= 1)"),
    ("agent-sim", ["bench", "--seconds", "0"], "argument --seconds: 0 is not a positive number (> 0)"),
])
def test_bad_counts_types_and_durations_are_usage_errors(prog, argv, message, capsys):
    """Before: a worker traceback (robot type 9, --envs 0: ZeroDivisionError), an IndexError
    (agent-sim bench --robots 0), int('x') (agent team --types) or an empty run (--episodes 0)."""
    from evaluation.cli import main as eval_main
    from simulator.cli import main as sim_main
    from training.cli import main as train_main

    entry = {"agent": main, "agent-train": train_main, "agent-eval": eval_main, "agent-sim": sim_main}[prog]
    with pytest.raises(SystemExit) as e:
        entry(argv)
    assert e.value.code == 2 and message in capsys.readouterr().err
