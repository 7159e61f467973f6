"""``agent-train``: train the sprint or stop skill with PPO, resumable from checkpoints.

    agent-train sprint --robot-type 0 --steps 200000000 --out runs/sprint_type0
    agent-train sprint --robot-type 0 --steps 200000000 --out runs/sprint_type0 --resume runs/sprint_type0
    agent-train stop --robot-type 0 --steps 40000000 --out runs/stop_type0 --sprint-model models/sprint_type0.onnx
    agent-train sprint --out runs/sprint_zp --zpredictor models/zpredictor_type0.json
    agent-train stop --robot-type 1 --init-from runs/stop_type0_rand --sprint-model models/sprint_type1.onnx --out runs/stop_type1

``--init-from`` starts a new run from another run's checkpoint (weights, observation
statistics and configs; same task), e.g. a type-1 stop fine-tuned from type 0's: a
transfer, not a resume (the step count and schedules restart). A source with other
observation/action sizes (type 0 -> type 4's toes) is mapped by name (``training.transfer``).

``--zpredictor`` makes the envs' world model use that fitted torso-height predictor; the
run records its file name, and ``agent-export`` names it in the policy metadata and copies
the file next to the ONNX model (where the runtime looks for it).

``--steps`` is the run's total target (a resumed run trains the remainder). A SIGTERM
or Ctrl-C writes a final checkpoint before exiting.
"""

from __future__ import annotations

import argparse
import json
import logging
import shlex
import signal
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from agent.cli_args import count, positive_float, positive_int, robot_type

log = logging.getLogger("training.cli")

DEFAULT_STEPS = {"sprint": 200_000_000, "stop": 40_000_000}  # paper §3.4


def build_parser() -> argparse.ArgumentParser:
    """The ``agent-train`` argument parser."""
    p = argparse.ArgumentParser(prog="agent-train", description="Train a NAO skill (sprint/stop) with PPO in the embedded simulator.")
    p.add_argument("task", choices=("sprint", "stop"))
    p.add_argument("--robot-type", type=robot_type, default=None, help="heterogeneous NAO type 0-4 (default 0, or the resumed run's)")
    p.add_argument("--steps", type=count, default=None, help="total control steps of the run (default: paper's 200M sprint / 40M stop; 0: no PPO steps, e.g. only clone a teacher)")
    p.add_argument("--out", type=Path, required=True, help="run directory (checkpoint/, progress.csv, tb/)")
    p.add_argument("--resume", type=Path, default=None, help="run or checkpoint directory to continue from")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--envs", type=positive_int, default=None, help="parallel robots (default 32)")
    p.add_argument("--workers", type=count, default=None, help="simulation processes (default 2; 0 = in-process)")
    p.add_argument("--n-steps", type=positive_int, default=None, help="rollout length per env (default: 4096 / envs, at least 1 rollout of 4096)")
    p.add_argument("--sprint-model", type=Path, default=None, help="stop task: ONNX sprint policy run before the hand-over")
    p.add_argument("--zpredictor", type=Path, default=None,
                   help="fitted z-predictor JSON (training.zpredictor) for the world model's torso height "
                        "(default: leg kinematics, or the resumed run's); the export names it in the metadata")
    p.add_argument("--checkpoint-minutes", type=positive_float, default=5.0)
    p.add_argument("--randomize", type=str, default="", help="JSON dict of training.config.RandomizationConfig fields")
    p.add_argument("--task-config", default=None, help='JSON overrides of the task config, e.g. \'{"start_mode": "keyframe"}\'')
    p.add_argument("--ppo-config", default=None,
                   help='JSON overrides of training.config.PPOConfig, e.g. \'{"target_kl": 0.02}\' '
                        "(on --resume only training.ppo.RESUMABLE_FIELDS: learning rate, clip range, target KL, ...)")
    p.add_argument("--init-gait", type=Path, default=None,
                   help="sprint, new run: start from this scripted gait (best.json of training.gait_search) "
                        "cloned into the policy (training.clone)")
    p.add_argument("--init-stop", choices=("hold", "slowdown"), default=None,
                   help="stop, new run: start from a scripted stop cloned into the policy: hold the target pose, "
                        "or slowdown = the sprint policy blended into the pose over 1 s (training.clone)")
    p.add_argument("--init-from", type=Path, default=None,
                   help="new run: start from this run's checkpoint (weights, normalisation, configs) -- e.g. another "
                        "robot type's policy of the same task (other observation/action layouts are mapped by name: "
                        "training.transfer)")
    p.add_argument("--clone-config", default=None, help="JSON overrides of training.clone.CloneConfig")
    p.add_argument("--action-std", type=float, default=None,
                   help="set the policy's action std (x units, every joint) before training, e.g. to explore again "
                        "on --resume once PPO has shrunk it; recorded in run.json")
    p.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    return p


def _configs(args: argparse.Namespace, state: dict[str, Any] | None) -> tuple[Any, Any, Any]:
    """The run's PPO, task and randomization configs: the resumed state's, then the CLI overrides (ValueError on bad input)."""
    from training.config import PPOConfig, RandomizationConfig, SprintConfig, StopConfig, from_dict, parse_overrides

    if state is not None:
        ppo = from_dict(PPOConfig, state["ppo"])
        task_cls = SprintConfig if args.task == "sprint" else StopConfig
        task = from_dict(task_cls, state["task_config"])
        rand = from_dict(RandomizationConfig, state["randomization"])
    else:
        ppo = PPOConfig()
        task = SprintConfig() if args.task == "sprint" else StopConfig()
        rand = RandomizationConfig()
    if args.randomize:
        rand = replace(rand, **parse_overrides("--randomize", args.randomize, rand))
    if args.task_config:
        task = replace(task, **parse_overrides("--task-config", args.task_config, task))
    if args.ppo_config:
        over = parse_overrides("--ppo-config", args.ppo_config, ppo)
        flags = {"n_envs": "--envs", "n_workers": "--workers", "n_steps": "--n-steps", "total_steps": "--steps"}
        given = sorted(set(over) & set(flags))
        if given:
            raise ValueError(f"--ppo-config: set {given} with {', '.join(flags[k] for k in given)}")
        if state is not None:
            from training.ppo import RESUMABLE_FIELDS

            fixed = sorted(set(over) - set(RESUMABLE_FIELDS))
            if fixed:
                raise ValueError(f"--ppo-config: {fixed} cannot change on resume (allowed: {', '.join(RESUMABLE_FIELDS)})")
        ppo = replace(ppo, **over)
    n_envs = args.envs if args.envs is not None else ppo.n_envs
    workers = args.workers if args.workers is not None else ppo.n_workers
    n_steps = args.n_steps if args.n_steps is not None else (ppo.n_steps if state is not None else max(1, -(-4096 // n_envs)))
    total = args.steps if args.steps is not None else (ppo.total_steps if state is not None else DEFAULT_STEPS[args.task])
    ppo = replace(ppo, n_envs=n_envs, n_workers=max(workers, 1), n_steps=n_steps, total_steps=total)
    if args.task == "stop" and args.sprint_model is not None:
        task = replace(task, sprint_model=str(args.sprint_model))
    if args.task == "stop" and not task.sprint_model:
        raise ValueError("agent-train stop needs --sprint-model")
    return ppo, task, rand


def _zpredictor_file(args: argparse.Namespace, state: dict[str, Any] | None) -> str:
    """The z-predictor file of this run: ``--zpredictor``, else the resumed run's, else "" (leg kinematics)."""
    if args.zpredictor is not None:
        return str(args.zpredictor)
    return str(state.get("zpredictor_path", "")) if state else ""


def _transfer_source(args: argparse.Namespace, robot_type: int) -> dict[str, Any] | None:
    """The state of ``--init-from``'s run if a ``robot_type`` run of ``args.task`` can start from it; None (logged) if not."""
    from training.checkpoint import read_state
    from training.envs import run_info

    try:
        source = read_state(args.init_from)
    except (OSError, ValueError, KeyError) as e:
        log.error("--init-from %s: no readable checkpoint (%s)", args.init_from, e)
        return None
    if source["task"] != args.task:
        log.error("--init-from %s is a %s run, not %s", args.init_from, source["task"], args.task)
        return None
    ours = run_info(args.task, robot_type, "")
    if source.get("obs_layout_version") != ours["obs_layout_version"]:
        log.error("--init-from %s: observation layout v%s, this version needs v%s", args.init_from,
                  source.get("obs_layout_version"), ours["obs_layout_version"])
        return None
    if source.get("obs_dim") != ours["obs_dim"] or source.get("joint_order") != ours["joint_order"]:
        log.info("--init-from %s: type %d's %s observations / %d joints mapped by name onto type %d's %d / %d "
                 "(training.transfer)", args.init_from, source["robot_type"], source.get("obs_dim"),
                 len(source.get("joint_order", [])), robot_type, ours["obs_dim"], len(ours["joint_order"]))
        source = dict(source, mapped=True)
    if args.task == "stop" and args.sprint_model is None and source["robot_type"] != robot_type:
        log.error("--init-from %s ran type %d's sprint before its stops: give type %d's with --sprint-model",
                  args.init_from, source["robot_type"], robot_type)
        return None
    return source


def _history(state: dict[str, Any] | None, name: str, key: str, value: Any, done_steps: int) -> list[dict[str, Any]]:
    """``state[name]`` (``[{key: v, "from_steps": n}, ...]``; inferred from ``state[key]`` if
    absent) with ``value`` appended if it differs from the last entry, from ``done_steps`` on."""
    history = list(state.get(name, [])) if state else []
    if state is not None and not history and state.get(key) is not None:
        history = [{key: state[key], "from_steps": 0}]
    if not history or history[-1][key] != value:
        history.append({key: value, "from_steps": int(done_steps)})
    return history


def _interrupt_once(signum: int, frame: Any) -> None:
    """SIGTERM handler: interrupt training (-> the final checkpoint) and ignore further SIGTERMs.

    GNU ``timeout`` and job schedulers signal the process and then its whole group, so a second
    SIGTERM arrives while the final checkpoint is being written; it must not abort that write."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt(signal.Signals(signum).name)


def main(argv: list[str] | None = None) -> int:
    """``agent-train``: train (or resume) a run; returns the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")

    from training.callbacks import TrainingCallback
    from training.checkpoint import INIT_KEYS, checkpoint_dir, read_state, write_checkpoint
    from training.config import to_dict
    from training.envs import make_vec_env, run_info
    from training.ppo import build_ppo, load_learner, set_action_std, wrap_normalize
    from training.vec import EnvWorkerError

    try:
        state = read_state(args.resume) if args.resume is not None else None
    except (OSError, ValueError) as e:  # missing or unreadable checkpoint
        log.error("--resume %s: %s", args.resume, e)
        return 2
    if state is not None and state["task"] != args.task:
        log.error("cannot resume a %s run as %s", state["task"], args.task)
        return 2
    robot_type = args.robot_type if args.robot_type is not None else (state["robot_type"] if state else 0)
    if state is not None and state["robot_type"] != robot_type:
        log.error("cannot resume a robot type %d run as type %d", state["robot_type"], robot_type)
        return 2
    source = None
    if args.init_from is not None:
        if state is not None or args.init_gait is not None or args.init_stop:
            log.error("--init-from starts a new run (not with --resume, --init-gait or --init-stop)")
            return 2
        source = _transfer_source(args, robot_type)
        if source is None:
            return 2
    try:
        ppo_cfg, task_cfg, rand_cfg = _configs(args, state if state is not None else source)
    except (ValueError, TypeError) as e:  # bad --randomize / --task-config JSON or keys, no sprint model
        log.error("%s", e)
        return 2
    if args.task == "stop":  # the envs' workers load it; refuse a bad file here, with its name, not as a worker crash
        from agent.policy.onnx_policy import load_policy
        from agent.robot import nao

        try:
            load_policy(task_cfg.sprint_model, nao(robot_type), behavior="sprint")
        except ValueError as e:  # ModelError: missing, unreadable, or not a sprint of this robot type
            log.error("sprint model: %s", e)
            return 2
    if args.action_std is not None and not (0.0 < args.action_std <= 1.0):
        log.error("--action-std must be in (0, 1], got %s", args.action_std)
        return 2
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    command = "agent-train " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    commands = (state.get("commands", []) if state else []) + [command]
    done_steps = int(state["steps"]) if state else 0
    wall_offset = float(state["wall_time_s"]) if state else 0.0

    if args.init_gait is not None and (state is not None or args.task != "sprint"):
        log.error("--init-gait starts a new sprint run (not with --resume or for %s)", args.task)
        return 2
    if args.init_stop and (state is not None or args.task != "stop"):
        log.error("--init-stop starts a new stop run (not with --resume or for %s)", args.task)
        return 2
    gait_params = clone_cfg = None
    if args.init_gait is not None or args.init_stop:
        from training.clone import CloneConfig, load_gait_params
        from training.config import parse_overrides

        try:
            gait_params = load_gait_params(args.init_gait) if args.init_gait is not None else None
            clone_cfg = replace(CloneConfig(), **parse_overrides("--clone-config", args.clone_config or "{}", CloneConfig()))
        except (ValueError, TypeError) as e:
            log.error("%s", e)
            return 2
    zpredictor = _zpredictor_file(args, state)
    if zpredictor:
        from agent.worldmodel.zpredictor import LinearZPredictor, ZPredictorFileError

        try:
            LinearZPredictor.load(zpredictor)  # fail before the workers start
        except ZPredictorFileError as e:
            log.error("%s", e)
            return 2
    try:
        venv = make_vec_env(args.task, robot_type, ppo_cfg.n_envs, ppo_cfg.n_workers if (args.workers is None or args.workers > 0) else 0,
                            args.seed + done_steps, task_cfg, rand_cfg, zpredictor=zpredictor)
    except EnvWorkerError as e:
        log.error("could not start the training environments: %s", e)
        return 1
    tb_dir = str(out / "tb")
    mapped: dict[str, int] | None = None  # training.transfer's counts when --init-from maps another layout
    if state is not None:
        model = load_learner(checkpoint_dir(args.resume), venv, tb_dir, ppo_cfg)
        log.info("resumed %s at %d steps (%.0f s of training so far)", args.resume, model.num_timesteps, wall_offset)
    elif source is not None and source.get("mapped"):
        from training.transfer import transfer_policy

        model = build_ppo(wrap_normalize(venv, ppo_cfg), ppo_cfg, args.seed, tb_dir)
        mapped = transfer_policy(checkpoint_dir(args.init_from), source["robot_type"], model, robot_type)
    elif source is not None:
        model = load_learner(checkpoint_dir(args.init_from), venv, tb_dir, ppo_cfg)
        model.num_timesteps = 0  # a new run: its own step count, and the schedules start again
        model.set_random_seed(args.seed)
        log.info("starting from %s (robot type %d, %d steps)", args.init_from, source["robot_type"], source["steps"])
    else:
        model = build_ppo(wrap_normalize(venv, ppo_cfg), ppo_cfg, args.seed, tb_dir)
    init: dict[str, Any] = {}
    if clone_cfg is not None:
        import time

        from training.clone import clone_teacher, gait_teacher, pose_teacher, slowdown_teacher

        if gait_params is not None:
            teacher, name = gait_teacher(gait_params, robot_type, ppo_cfg.n_envs), f"gait {args.init_gait}"
        else:
            from training.envs import stop_target_body_deg

            body = stop_target_body_deg(robot_type)
            if args.init_stop == "hold":
                teacher, name = pose_teacher(body, robot_type, ppo_cfg.n_envs), "stop pose"
            else:
                from training.envs import OnnxBatchPolicy

                teacher, name = slowdown_teacher(OnnxBatchPolicy(task_cfg.sprint_model), body, robot_type), "sprint slowing into the stop pose"
        t0 = time.time()
        stats = clone_teacher(model, teacher, clone_cfg, seed=args.seed)
        wall_offset += time.time() - t0
        init = {"init_clone": {"teacher": name, "clone": to_dict(clone_cfg), **stats, "wall_s": round(time.time() - t0, 1)}}
        log.info("cloned the %s: %s", name, init["init_clone"])
    elif source is not None:
        init = {"init_from": {"run": str(args.init_from), "robot_type": source["robot_type"], "steps": int(source["steps"]),
                              "wall_time_s": float(source.get("wall_time_s", 0.0)), "physics_hash": source.get("physics_hash", ""),
                              **({"mapped_by_name": mapped} if mapped else {})}}
    elif state is not None:
        init = {k: state[k] for k in INIT_KEYS if k in state}
    if args.action_std is not None:
        set_action_std(model, args.action_std)
        init["action_std_resets"] = init.get("action_std_resets", []) + [
            {"at_steps": int(model.num_timesteps), "action_std": args.action_std}]
    base_state = {
        "task": args.task,
        "robot_type": robot_type,
        "seed": args.seed,
        "ppo": to_dict(ppo_cfg),
        "task_config": to_dict(task_cfg),
        "randomization": to_dict(rand_cfg),
        "commands": commands,
        **run_info(args.task, robot_type, zpredictor),
        **init,
    }
    if state is not None and state.get("physics_hash") and state["physics_hash"] != base_state["physics_hash"]:
        log.warning("the simulator physics changed since this checkpoint (%s -> %s): the policy continues "
                    "training on the new physics", state["physics_hash"], base_state["physics_hash"])
    if state is not None and state.get("mujoco_version", base_state["mujoco_version"]) != base_state["mujoco_version"]:
        log.warning("this checkpoint trained on MuJoCo %s, this install has %s: its results will differ",
                    state["mujoco_version"], base_state["mujoco_version"])
    base_state["physics_history"] = _history(state, "physics_history", "physics_hash", base_state["physics_hash"], done_steps)
    base_state["env_history"] = _history(state, "env_history", "env_version", base_state["env_version"], done_steps)
    (out / "run.json").write_text(json.dumps(base_state, indent=1, sort_keys=True))

    def save(m: Any, steps: int, wall_time_s: float) -> None:
        write_checkpoint(m, out, dict(base_state, steps=int(steps), wall_time_s=round(wall_time_s, 1)))

    if clone_cfg is not None:
        save(model, model.num_timesteps, wall_offset)  # the cloned policy itself, before any PPO update

    cb = TrainingCallback(out / "progress.csv", save, ppo_cfg.total_steps, args.checkpoint_minutes * 60.0, wall_offset, progress_bar=not args.no_progress)

    signal.signal(signal.SIGTERM, _interrupt_once)
    remaining = ppo_cfg.total_steps - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=cb, reset_num_timesteps=state is None, tb_log_name="ppo", progress_bar=False)
        else:
            log.info("nothing to do: %d steps done, target %d", model.num_timesteps, ppo_cfg.total_steps)
    except KeyboardInterrupt as stop:
        log.info("interrupted (%s) at %d steps; writing a final checkpoint", stop or "SIGINT", model.num_timesteps)
        cb.checkpoint()
    except EnvWorkerError as e:  # the policy and its statistics are intact: keep them for --resume
        log.error("training stopped at %d steps: %s; writing a final checkpoint", model.num_timesteps, e)
        cb.checkpoint()
        return 1
    finally:
        venv.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
