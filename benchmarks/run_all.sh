#!/usr/bin/env bash
# Re-measure every figure the README quotes (run on an otherwise idle machine; ~15 min).
# Results land in benchmarks/*.json and docs/img/.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
BIN=$(dirname "$PY")
# check_pair.py exits 1 when a pair fails the rule; its JSON holds the verdict either way, and the demos vary with
# the vision phase, so a failing pair does not stop this script
pair_check() { $PY benchmarks/check_pair.py "$@" || true; }
$PY benchmarks/run_replay_all.py                                   # fidelity vs the real server
$PY benchmarks/bench_heading.py                                    # world-model heading vs myorien
$PY benchmarks/bench_parser.py > benchmarks/parser_results.txt     # parse/encode speed
$PY benchmarks/bench_cycle.py > benchmarks/cycle_results.json      # control cycle, other core busy
$PY benchmarks/bench_sim_repeat.py --runs 7 --robots 64 --seconds 10 --out benchmarks/sim_bench.json > /dev/null
$PY benchmarks/bench_env.py --envs 32 128 --workers 2 --seconds 15 --json benchmarks/env_bench.json          # fresh policy
$PY benchmarks/bench_env.py --envs 32 128 --workers 2 --seconds 15 --no-update --checkpoint runs/sprint_type0_rand \
    --json benchmarks/env_bench_running.json                                                                  # a policy that runs
$BIN/agent-eval sprint --model models/sprint_type0.onnx --episodes 1000 --workers 2 \
    --plots docs/img/eval --out benchmarks/eval_sprint_type0.json --no-progress > /dev/null
$BIN/agent-eval stop --sprint-model models/sprint_type0.onnx --stop-model models/stop_type0.onnx \
    --episodes-per-extent 20 --workers 2 --plots docs/img/eval --out benchmarks/eval_stop_type0.json \
    --no-progress > /dev/null
$PY benchmarks/gait_limits.py --models models/sprint_type{0,1,2,3,4}.onnx --out benchmarks/gait_limits_types.json > /dev/null
$BIN/agent-eval stop --sprint-model models/sprint_type0.onnx --stop-model models/stop_type0.onnx \
    --extents 2.0,2.5,3.0,3.5,4.0,4.5,5.0 --episodes-per-extent 20 --workers 2 --out benchmarks/eval_stop_type0_long.json \
    --no-progress > /dev/null                                                                     # past the paper's sweep
$BIN/agent-eval stop --sprint-model models/sprint_type0.onnx --stop-model models/stop_type0.onnx \
    --extents 4.0 --episodes-per-extent 100 --workers 2 --out benchmarks/eval_stop_type0_top.json \
    --no-progress > /dev/null                                                                     # from top speed
$PY benchmarks/bench_randomization.py --model models/sprint_type0.onnx --episodes 50 \
    --out benchmarks/randomization_type0.json > /dev/null                 # cost of each randomisation
$PY benchmarks/eval_types.py --episodes 100 --stop-per-extent 10 > /dev/null          # every type's models
$PY -m training.plots runs/sprint_type0 docs/img/sprint_type0_curve.png
$PY -m training.plots runs/sprint_type0_v2 docs/img/sprint_type0_v2_curve.png
$PY -m training.plots runs/sprint_type0_gait docs/img/sprint_type0_gait_curve.png
$PY -m training.plots runs/stop_type0_pose docs/img/stop_type0_pose_curve.png
$PY -m training.plots runs/sprint_type0_rand docs/img/sprint_type0_rand_curve.png
$PY -m training.plots runs/stop_type0_rand docs/img/stop_type0_rand_curve.png
$PY -m training.plots runs/stop_type4_pose docs/img/stop_type4_pose_curve.png
$PY -m training.plots runs/stop_type4_from0 docs/img/stop_type4_from0_curve.png
$PY -m training.plots runs/sprint_type0_explore docs/img/sprint_type0_explore_curve.png
$PY -m training.plots runs/stop_type0_fast docs/img/stop_type0_fast_curve.png
$PY -m training.plots runs/stop_type0_sweep docs/img/stop_type0_sweep_curve.png
$PY -m training.plots runs/stop_type0_top docs/img/stop_type0_top_curve.png
$PY -m training.plots runs/stop_type0_v3 docs/img/stop_type0_v3_curve.png
$PY -m training.plots runs/stop_type0_std docs/img/stop_type0_std_curve.png
$PY -m training.plots runs/sprint_type1_from0 docs/img/sprint_type1_from0_curve.png
$PY -m training.plots runs/stop_type1_from0_v2 docs/img/stop_type1_from0_v2_curve.png
$PY -m training.plots runs/sprint_type2_from0_v2 docs/img/sprint_type2_from0_v2_curve.png
$PY -m training.plots runs/stop_type2_from0_v3 docs/img/stop_type2_from0_v3_curve.png
$PY -m training.plots runs/sprint_type3_from0 docs/img/sprint_type3_from0_curve.png
$PY -m training.plots runs/stop_type3_from0_v2 docs/img/stop_type3_from0_v2_curve.png
$PY benchmarks/handover_gate.py --sprint-model runs/sprint_type0_explore/sprint_90.5M.onnx \
    --stop-model runs/stop_type0_v3/stop_42.9M_for_90.5M_sprint.onnx --extent 4.0 --phases 5 --episodes 300 \
    --raw benchmarks/handover_gate_v3_42.9M.npz --out benchmarks/handover_gate_v3_42.9M.json > /dev/null  # gait-phase gate
for s in 0 7; do  # the same gate with the 52.64M stop, two seeds
  $PY benchmarks/handover_gate.py --sprint-model runs/sprint_type0_explore/sprint_90.5M.onnx \
      --stop-model runs/stop_type0_std/stop_52.6M_for_90.5M_sprint.onnx --extent 4.0 --phases 5 --episodes 200 --seed $s \
      --raw benchmarks/handover_gate_std_52.6M_seed$s.npz --out benchmarks/handover_gate_std_52.6M_seed$s.json > /dev/null
done
$PY benchmarks/handover_gate.py --sprint-model runs/sprint_type0_explore/sprint_90.5M.onnx \
    --stop-model runs/stop_type0_std/stop_52.6M_for_90.5M_sprint.onnx --extent 1.08 --phases 6 --episodes 50 \
    --raw benchmarks/handover_gate_std_52.6M_run-up_1.08.npz --out benchmarks/handover_gate_std_52.6M_run-up_1.08.json > /dev/null
S90=runs/sprint_type0_explore/sprint_90.5M.onnx; S52=runs/stop_type0_std/stop_52.6M_for_90.5M_sprint.onnx
G52=benchmarks/eval_stop_type0_std_52.6M_vs_90.5M_gate26acc0; GATE="--gate-lean-deg 26 --gate-acc-y 0 --workers 2 --no-progress"
for s in 7 0; do  # the gated hand-over: lean <= 26 deg and forward specific force <= 0
  $BIN/agent-eval stop --sprint-model $S90 --stop-model $S52 --extents 4.0 --episodes-per-extent 100 --seed $s $GATE \
      --out ${G52}_top_seed$s.json > /dev/null
done
for s in 0 1; do
  $BIN/agent-eval stop --sprint-model $S90 --stop-model $S52 --extents 0.42:1.80:0.06 --episodes-per-extent 10 --seed $s $GATE \
      --out ${G52}_sweep_seed$s.json > /dev/null
done
$BIN/agent-eval stop --sprint-model $S90 --stop-model $S52 --extents 4.0:4.24:0.06 --episodes-per-extent 100 --seed 0 $GATE \
    --out ${G52}_gaitperiod.json > /dev/null
$PY benchmarks/stop_alternatives.py chain --slow models/sprint_type0.onnx --stop models/stop_type0.onnx \
    --slow-steps 0 8 16 --extents 4.0 --out benchmarks/stop_chain.json  # fast sprint -> slow sprint -> stop
$PY benchmarks/stop_alternatives.py ensemble runs/stop_type0_v3/stop_{42.9M,44.5M,45.7M,46.7M,47.5M}_for_90.5M_sprint.onnx \
    --out benchmarks/stop_ensemble_v3_5.json  # against stop_ensemble_v3_47.5M_alone.json
pair_check --sprint-model models/sprint_type0.onnx --stop-model models/stop_type0.onnx \
    --sprint-episodes 0 --out benchmarks/check_pair_shipped.json          # the shipping rule, type 0
# the pairs types 1-3 shipped in sessions 14-15, named by their run exports (models/ has newer stops since)
pair_check --sprint-model runs/sprint_type1_from0/sprint_5.4M.onnx \
    --stop-model runs/stop_type1_from0_v2/stop_3.3M_for_5.4M_sprint.onnx \
    --out benchmarks/check_pair_type1_s14.json                               # type 1 (misses seed 7)
pair_check --sprint-model runs/sprint_type2_from0_v2/sprint_3.4M.onnx \
    --stop-model runs/stop_type2_from0_v3/stop_2.2M.onnx --out benchmarks/check_pair_type2_s15.json  # type 2
pair_check --sprint-model runs/sprint_type3_from0/sprint_18.5M.onnx \
    --stop-model runs/stop_type3_from0_v2/stop_1.3M.onnx --out benchmarks/check_pair_type3_s15.json  # type 3
$BIN/agent-eval sprint --model runs/sprint_type0_more/sprint_97.9M.onnx --episodes 1000 --workers 2 \
    --out benchmarks/eval_sprint_type0_more_97.9M.json --no-progress > /dev/null     # the unshipped continuation
for zp in "models/sprint_type0.onnx zpredictor_on_sprint_type0" "runs/sprint_type0_more/sprint_97.9M.onnx zpredictor_on_sprint_type0_more_97.9M"; do
  set -- $zp  # the refitted z-predictor on fresh rollouts (the fit used seeds 0 and 1)
  $PY -m training.zpredictor --evaluate models/zpredictor_type0.json --sprint-model $1 --seed 10 > benchmarks/$2.json
done
EV="--workers 2 --no-progress"
$BIN/agent-eval sprint --model runs/sprint_type0_more/sprint_102.1M.onnx --episodes 200 $EV \
    --out benchmarks/eval_sprint_type0_more_102.1M_200.json > /dev/null              # fall_penalty 3 screens
$BIN/agent-eval sprint --model runs/sprint_type0_more/sprint_103.1M.onnx --episodes 1000 $EV \
    --out benchmarks/eval_sprint_type0_more_103.1M.json > /dev/null
$BIN/agent-eval sprint --model runs/sprint_type2_from0_v2/sprint_3.4M.onnx --episodes 200 $EV \
    --out benchmarks/eval_sprint_type2_from0_v2_3.4M.json > /dev/null
$BIN/agent-eval sprint --model runs/sprint_type3_from0/sprint_18.5M.onnx --episodes 200 $EV \
    --out benchmarks/eval_sprint_type3_from0_18.5M.json > /dev/null
$BIN/agent-eval sprint --model runs/sprint_type4_from0_v2/sprint_2.5M.onnx --episodes 200 $EV \
    --out benchmarks/eval_sprint_type4_from0_v2_2.5M.json > /dev/null
pair_check --sprint-model runs/sprint_type0_more/sprint_103.1M.onnx --stop-model models/stop_type0.onnx \
    --sprint-episodes 0 --out benchmarks/check_pair_type0_103.1M_shipped_stop.json  # the old stop fails behind it
pair_check --sprint-model runs/sprint_type0_more/sprint_103.1M.onnx \
    --stop-model runs/stop_type0_for103/stop_1.8M.onnx --sprint-episodes 0 --out benchmarks/check_pair_type0_s15.json
pair_check --sprint-model runs/sprint_type0_more/sprint_103.1M.onnx \
    --stop-model runs/stop_type0_for103/stop_1.8M.onnx --sprint-episodes 0 --out benchmarks/check_pair_type0_s16.json  # shipped in session 16
$PY -m training.plots runs/sprint_type0_more docs/img/sprint_type0_more_curve.png
$PY -m training.plots runs/stop_type0_for103 docs/img/stop_type0_for103_curve.png
pair_check --sprint-model runs/sprint_type4_from0_v2/sprint_8.4M.onnx \
    --stop-model runs/stop_type4_from0_v2/stop_2.1M.onnx --out benchmarks/check_pair_type4_s16.json  # type 4
$BIN/agent-eval sprint --model runs/sprint_type4_from0_v2/sprint_8.4M.onnx --episodes 200 --workers 2 \
    --out benchmarks/eval_sprint_type4_from0_v2_8.4M.json --no-progress > /dev/null
$PY -m training.plots runs/sprint_type4_from0_v2 docs/img/sprint_type4_from0_v2_curve.png
$PY -m training.plots runs/stop_type4_from0_v2 docs/img/stop_type4_from0_v2_curve.png
S103=runs/sprint_type0_more/sprint_103.1M.onnx; S111=runs/sprint_type0_more/sprint_111.9M.onnx
for T in 1.7M 2.4M; do  # the travel penalty
  M=runs/stop_type0_travel/stop_$T.onnx; B=benchmarks/eval_stop_type0_travel_$T
  for s in 7 0; do
    $BIN/agent-eval stop --sprint-model $S103 --stop-model $M --extents 4.0 --episodes-per-extent 100 \
        --seed $s --workers 2 --no-progress --out ${B}_top_seed$s.json > /dev/null
  done
  $BIN/agent-eval stop --sprint-model $S103 --stop-model $M --extents 0.42:1.80:0.06 \
      --episodes-per-extent 10 --seed 0 --workers 2 --no-progress --out ${B}_sweep.json > /dev/null
done
$BIN/agent-eval sprint --model runs/sprint_type0_more/sprint_109.5M.onnx --episodes 200 --workers 2 \
    --out benchmarks/eval_sprint_type0_more_109.5M_200.json --no-progress > /dev/null
# session 17
$BIN/agent --behavior sprint --seconds 20 > benchmarks/demo_sprint.txt 2>&1
$BIN/agent --behavior sprint --target -4 0 --seconds 20 > benchmarks/demo_sprint_stop.txt 2>&1
$BIN/agent-eval sprint --model $S103 --episodes 1000 --seed 1 $EV --out benchmarks/eval_sprint_type0_more_103.1M_1000_seed1.json > /dev/null
$BIN/agent-eval sprint --model $S111 --episodes 200 $EV --out benchmarks/eval_sprint_type0_more_111.9M_200.json > /dev/null
$BIN/agent-eval sprint --model $S111 --episodes 1000 $EV --out benchmarks/eval_sprint_type0_more_111.9M_1000.json > /dev/null
$BIN/agent-eval sprint --model $S111 --episodes 1000 --seed 1 $EV --out benchmarks/eval_sprint_type0_more_111.9M_1000_seed1.json > /dev/null
$PY benchmarks/bench_randomization.py --model $S111 --episodes 50 --out benchmarks/randomization_type0_more_111.9M.json > /dev/null
pair_check --sprint-model $S111 --stop-model models/stop_type0.onnx --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_111.9M_shipped_stop.json
for x in "3.4M 103.1M" "4.4M 103.1M" "5.7M 111.9M" "6.9M 103.1M"; do  # travel-penalty stop screens
  set -- $x
  pair_check --sprint-model runs/sprint_type0_more/sprint_$2.onnx --stop-model runs/stop_type0_travel/stop_$1.onnx \
      --sprint-episodes 0 --out benchmarks/check_pair_type0_travel_$1_vs_$2.json
done
pair_check --sprint-model $S103 --stop-model runs/stop_type0_travel/stop_8.2M.onnx --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_s17.json                                       # shipped in session 17
pair_check --sprint-model $S111 --stop-model runs/stop_type0_travel50/stop_1.9M.onnx --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_travel50_1.9M_vs_111.9M.json
# session 18
$PY benchmarks/compare_stops.py --sprint-model models/sprint_type0.onnx --stop-models models/stop_type0.onnx \
    runs/stop_type0_travel/stop_12.56M.onnx runs/stop_type0_travel/stop_14.4M.onnx --episodes 1000 \
    --out benchmarks/compare_stops_type0_s18.json
$PY benchmarks/compare_stops.py --sprint-model runs/sprint_type4_from0_v2/sprint_8.4M.onnx --stop-models runs/stop_type4_from0_v2/stop_2.1M.onnx \
    runs/stop_type4_travel/stop_1.3M.onnx runs/stop_type4_travel/stop_3.1M.onnx --episodes 500 \
    --out benchmarks/compare_stops_type4_s18.json
pair_check --sprint-model runs/sprint_type4_from0_v2/sprint_8.4M.onnx --stop-model runs/stop_type4_travel/stop_3.1M.onnx \
    --sprint-episodes 0 --out benchmarks/check_pair_type4_travel_3.1M.json
$PY -m training.plots runs/stop_type4_travel docs/img/stop_type4_travel_curve.png
pair_check --sprint-model runs/sprint_type0_more/sprint_103.1M.onnx --stop-model runs/stop_type0_travel/stop_12.56M.onnx \
    --sprint-episodes 0 --out benchmarks/check_pair_type0_travel_12.6M_vs_103.1M.json
for s in 0 7 1 2; do  # the lean-gated hand-over with the shipped pair
  $BIN/agent-eval stop --sprint-model models/sprint_type0.onnx --stop-model models/stop_type0.onnx --extents 4.0 \
      --episodes-per-extent 100 --seed $s --gate-lean-deg 26 --gate-max-steps 4 --workers 2 --no-progress \
      --out benchmarks/eval_stop_type0_shipped_gate26_top_seed$s.json > /dev/null
done
$PY -m training.plots runs/stop_type0_travel docs/img/stop_type0_travel_curve.png
$PY -m training.plots runs/stop_type0_safe docs/img/stop_type0_safe_curve.png
$PY benchmarks/stop_fall_states.py --sprint-model models/sprint_type0.onnx --stop-model models/stop_type0.onnx \
    --out benchmarks/stop_fall_states_type0.json
# session 19: 720-stop sweeps (30 per extent, seed 3) of the type-3 and type-4 stops, before and after the travel price
# Each measurement names the run exports it ran (models/ moves on when a type ships a new model); the sprints
# of types 1-4 below are byte-identical to their models/ files of sessions 15-22.
T1S=runs/sprint_type1_from0/sprint_5.4M.onnx; T2S=runs/sprint_type2_from0_v2/sprint_3.4M.onnx
T3S=runs/sprint_type3_from0/sprint_18.5M.onnx; T4S=runs/sprint_type4_from0_v2/sprint_8.4M.onnx
sprint_screen() {  # sprint_screen RUN EXPORT START EPISODES [SEED]: runs/RUN/sprint_EXPORT.onnx, seed SEED (default 0)
  local sd=${5:-0}
  $BIN/agent-eval sprint --model runs/$1/sprint_$2.onnx --episodes $4 --seed $sd --start $3 $EV \
      --out benchmarks/eval_${1}_${2}_${3}_${4}_seed$sd.json > /dev/null
}
stop_top() {  # stop_top SPRINT_MODEL STOP_MODEL EPISODES SEED NAME [FLAGS...]: hand-overs at 4.0 s -> benchmarks/NAME.json
  $BIN/agent-eval stop --sprint-model $1 --stop-model $2 --extents 4.0 --episodes-per-extent $3 --seed $4 \
      --workers 2 --no-progress --out benchmarks/$5.json "${@:6}" > /dev/null
}
sweep720() {  # sweep720 TYPE NAME STOP_MODEL SESSION SPRINT_MODEL
  $BIN/agent-eval stop --sprint-model $5 --stop-model $3 --extents 0.42:1.80:0.06 \
      --episodes-per-extent 30 --seed 3 --workers 2 --no-progress --out benchmarks/eval_stop_type${1}_${2}_${4}_sweep720.json > /dev/null
}
# type 4 ships runs/stop_type4_travel/stop_3.1M.onnx (the stop before: runs/stop_type4_from0_v2/stop_2.1M.onnx)
sweep720 4 2.1M runs/stop_type4_from0_v2/stop_2.1M.onnx s19 $T4S
sweep720 4 travel_3.1M runs/stop_type4_travel/stop_3.1M.onnx s19 $T4S
$PY benchmarks/compare_stops.py --sprint-model $T4S --stop-models runs/stop_type4_from0_v2/stop_2.1M.onnx \
    runs/stop_type4_travel/stop_3.1M.onnx --episodes 500 --seed 1 --out benchmarks/compare_stops_type4_s19_seed1.json
pair_check --sprint-model $T4S --stop-model runs/stop_type4_travel/stop_3.1M.onnx \
    --sprint-episodes 0 --out benchmarks/check_pair_type4_s19.json
# type 3 ships runs/stop_type3_travel/stop_1.7M.onnx (the stop before: runs/stop_type3_from0_v2/stop_1.3M.onnx)
sweep720 3 1.3M runs/stop_type3_from0_v2/stop_1.3M.onnx s19 $T3S
sweep720 3 travel_1.7M runs/stop_type3_travel/stop_1.7M.onnx s19 $T3S
$PY benchmarks/compare_stops.py --sprint-model $T3S --stop-models runs/stop_type3_from0_v2/stop_1.3M.onnx \
    runs/stop_type3_travel/stop_1.7M.onnx --episodes 500 --seed 0 --out benchmarks/compare_stops_type3_s19.json
$PY benchmarks/compare_stops.py --sprint-model $T3S --stop-models runs/stop_type3_from0_v2/stop_1.3M.onnx \
    runs/stop_type3_travel/stop_1.7M.onnx --episodes 500 --seed 1 --out benchmarks/compare_stops_type3_s19_seed1.json
pair_check --sprint-model $T3S --stop-model runs/stop_type3_travel/stop_1.7M.onnx \
    --sprint-episodes 0 --out benchmarks/check_pair_type3_travel_1.7M.json
$PY -m training.plots runs/stop_type3_travel docs/img/stop_type3_travel_curve.png
for s in 0 1; do  # type 0's sprint at 128.90M steps (not shipped)
  $BIN/agent-eval sprint --model runs/sprint_type0_more/sprint_128.9M.onnx --episodes 1000 --seed $s $EV \
      --out benchmarks/eval_sprint_type0_more_128.9M_1000_seed$s.json > /dev/null
done
# session 21: type 0's fall-penalty-10 sprint at 153.36M behind the stop shipped with the 103.10M sprint (it falls)
S153=runs/sprint_type0_fp10/sprint_153.4M.onnx; S0OLD=runs/stop_type0_travel/stop_8.2M.onnx
for s in 0 1; do
  $BIN/agent-eval sprint --model $S153 --episodes 1000 --seed $s $EV --out benchmarks/eval_sprint_type0_fp10_153.4M_1000_seed$s.json > /dev/null
done
$BIN/agent-eval stop --sprint-model $S153 --stop-model $S0OLD --extents 4.0 --episodes-per-extent 500 --seed 0 $EV \
    --out benchmarks/eval_stop_type0_behind_fp10_153.4M_top500.json > /dev/null
pair_check --sprint-model $S153 --stop-model $S0OLD \
    --sprint-episodes 0 --out benchmarks/check_pair_type0_fp10_153.4M.json  # fails: 5/100, 13/100
$PY -m training.plots runs/sprint_type0_fp10 docs/img/sprint_type0_fp10_curve.png
# session 21: type 1 ships runs/stop_type1_travel/stop_2.6M.onnx (the stop before: runs/stop_type1_from0_v2/stop_3.3M_for_5.4M_sprint.onnx)
T1OLD=runs/stop_type1_from0_v2/stop_3.3M_for_5.4M_sprint.onnx; T1NEW=runs/stop_type1_travel/stop_2.6M.onnx
for s in 0 1; do
  $PY benchmarks/compare_stops.py --sprint-model $T1S --stop-models $T1OLD $T1NEW \
      --episodes 500 --seed $s --out benchmarks/compare_stops_type1_s21_seed$s.json
done
sweep720 1 stop_type1 $T1OLD s21 $T1S
sweep720 1 travel_2.6M $T1NEW s21 $T1S
pair_check --sprint-model $T1S --stop-model $T1NEW \
    --sprint-episodes 0 --out benchmarks/check_pair_type1_travel_2.6M.json
$PY -m training.plots runs/stop_type1_travel docs/img/stop_type1_travel_curve.png
# session 21: type 0 ships the 153.36M sprint with runs/stop_type0_for153/stop_2.9M.onnx
$PY benchmarks/compare_stops.py --sprint-model $S153 --stop-models $S0OLD \
    runs/stop_type0_for153/stop_2.9M.onnx --episodes 500 --seed 1 --out benchmarks/compare_stops_type0_for153_2.9M_seed1.json
pair_check --sprint-model $S153 --stop-model runs/stop_type0_for153/stop_2.9M.onnx \
    --sprint-episodes 0 --out benchmarks/check_pair_type0_fp10_153.4M_for153_2.9M.json
$BIN/agent-eval stop --sprint-model models/sprint_type0.onnx --stop-model models/stop_type0.onnx --extents 4.0 \
    --episodes-per-extent 100 --seed 7 $EV --out benchmarks/eval_stop_type0_top_seed7.json > /dev/null  # seed 0: eval_stop_type0_top.json
$PY -m training.plots runs/stop_type0_for153 docs/img/stop_type0_for153_curve.png
# session 22: type 0's fp10 sprint resumed 153.36M -> 164.27M with --steps 300000000 (not shipped: no better)
S164=runs/sprint_type0_fp10/sprint_164.3M.onnx
$BIN/agent-eval sprint --model $S164 --episodes 1000 --seed 0 $EV --out benchmarks/eval_sprint_type0_fp10_164.3M_1000_seed0.json > /dev/null
# session 22: type 1's sprint fine-tuned from type 0's 164.27M (not shipped: no stop yet; 8.0M regressed at the start, 10.9M after lr 3e-5)
for m in 5.0M 8.0M 10.9M; do
  $BIN/agent-eval sprint --model runs/sprint_type1_from164/sprint_$m.onnx --episodes 1000 --seed 0 $EV \
      --out benchmarks/eval_sprint_type1_from164_${m}_1000_seed0.json > /dev/null
done
# session 22: type 2 ships runs/stop_type2_travel/stop_1.6M.onnx (the stop before: runs/stop_type2_from0_v3/stop_2.2M.onnx)
T2OLD=runs/stop_type2_from0_v3/stop_2.2M.onnx; T2NEW=runs/stop_type2_travel/stop_1.6M.onnx
for s in 0 1; do
  $PY benchmarks/compare_stops.py --sprint-model $T2S --stop-models $T2OLD $T2NEW \
      --episodes 500 --seed $s --out benchmarks/compare_stops_type2_s22_seed$s.json
done
sweep720 2 from0_v3_2.2M $T2OLD s22 $T2S
sweep720 2 travel_1.6M $T2NEW s22 $T2S
pair_check --sprint-model $T2S --stop-model $T2NEW \
    --sprint-episodes 0 --out benchmarks/check_pair_type2_travel_1.6M.json
$PY -m training.plots runs/stop_type2_travel docs/img/stop_type2_travel_curve.png
# session 23: type 1's stop against the 10.87M sprint (runs/stop_type1_for10); that sprint stumbles after the runtime's
# start, so it is fine-tuned on it (runs/sprint_type1_kf, start_mode keyframe) and the stop re-tuned (runs/stop_type1_for12);
# type 1 ships runs/sprint_type1_kf/sprint_12.2M.onnx with runs/stop_type1_for12/stop_5.6M.onnx
S109=runs/sprint_type1_from164/sprint_10.9M.onnx; S122=runs/sprint_type1_kf/sprint_12.2M.onnx
T1P=runs/stop_type1_travel/stop_2.6M.onnx; T1A=runs/stop_type1_for10/stop_3.5M.onnx
T1B=runs/stop_type1_for12/stop_4.6M.onnx; T1C=runs/stop_type1_for12/stop_5.6M.onnx
$BIN/agent-eval sprint --model $S109 --episodes 1000 --seed 1 $EV --out benchmarks/eval_sprint_type1_from164_10.9M_1000_seed1.json > /dev/null
$BIN/agent-eval sprint --model $S122 --episodes 1000 --seed 0 $EV --out benchmarks/eval_sprint_type1_kf_12.2M_1000_seed0.json > /dev/null
sprint_screen sprint_type1_from164 10.9M keyframe 1000
sprint_screen sprint_type1_kf 12.2M keyframe 1000
# the 10.87M sprint exported without its heading correction (agent-export runs/sprint_type1_from164 OUT at 10.87M)
sprint_screen sprint_type1_from164 10.9M_nobias keyframe 200
sprint_screen sprint_type0_fp10 153.4M keyframe 200
for s in 0 1; do
  $PY benchmarks/compare_stops.py --sprint-model $S109 --stop-models $T1P $T1A --episodes 500 --seed $s \
      --out benchmarks/compare_stops_type1_s23_seed$s.json
  $PY benchmarks/compare_stops.py --sprint-model $S122 --stop-models $T1A $T1B $T1C --episodes 500 --seed $s \
      --out benchmarks/compare_stops_type1_s23_kf_seed$s.json
done
sweep720 1 travel_2.6M $T1P s23 $S109
sweep720 1 for10_3.5M $T1A s23 $S109
sweep720 1 for12_5.6M $T1C s23 $S122
pair_check --sprint-model $S109 --stop-model $T1A --sprint-episodes 0 \
    --out benchmarks/check_pair_type1_for10_3.5M.json        # fails: the demos (3/10, 7/10)
pair_check --sprint-model $S122 --stop-model $T1A --sprint-episodes 0 \
    --out benchmarks/check_pair_type1_kf_12.2M_for10_3.5M.json  # fails: 4/100 (seed 7), 10/240, 1/10 demos
pair_check --sprint-model $S122 --stop-model $T1B --sprint-episodes 0 \
    --out benchmarks/check_pair_type1_kf_12.2M_for12_4.6M.json  # fails: 3/100 (seed 0)
pair_check --sprint-model $S122 --stop-model $T1C --sprint-episodes 0 \
    --out benchmarks/check_pair_type1_kf_12.2M_for12_5.6M.json
$PY -m training.plots runs/sprint_type1_from164 docs/img/sprint_type1_from164_curve.png
$PY -m training.plots runs/sprint_type1_kf docs/img/sprint_type1_kf_curve.png
$PY -m training.plots runs/stop_type1_for10 docs/img/stop_type1_for10_curve.png
$PY -m training.plots runs/stop_type1_for12 docs/img/stop_type1_for12_curve.png
# session 23: type 2's sprint from type 0's 164.27M (keyframe start, lr 3e-5), screening of its 2.20M export (not shipped)
for st in placed keyframe; do sprint_screen sprint_type2_from164 2.2M $st 200; done
# session 24: type 2 ships runs/sprint_type2_from164/sprint_6.1M.onnx with runs/stop_type2_for6/stop_2.2M.onnx
S61=runs/sprint_type2_from164/sprint_6.1M.onnx; T2P=runs/stop_type2_travel/stop_1.6M.onnx
T2A=runs/stop_type2_for6/stop_2.2M.onnx; T2B=runs/stop_type2_for6/stop_3.8M.onnx
for st in placed keyframe; do
  sprint_screen sprint_type2_from164 6.1M $st 200
  sprint_screen sprint_type2_from164 6.1M $st 1000
done
$PY benchmarks/compare_stops.py --sprint-model $S61 --stop-models $T2P $T2A --episodes 500 --seed 0 \
    --out benchmarks/compare_stops_type2_s24_mid_seed0.json
for s in 0 1; do
  $PY benchmarks/compare_stops.py --sprint-model $S61 --stop-models $T2A $T2B --episodes 500 --seed $s \
      --out benchmarks/compare_stops_type2_s24_seed$s.json
done
sweep720 2 for6_2.2M $T2A s24 $S61
sweep720 2 for6_3.8M $T2B s24 $S61
pair_check --sprint-model $S61 --stop-model $T2B --sprint-episodes 0 \
    --out benchmarks/check_pair_type2_from164_6.1M_for6_3.8M.json  # fails: 3/100, 3/100
pair_check --sprint-model $S61 --stop-model $T2A --sprint-episodes 0 \
    --out benchmarks/check_pair_type2_from164_6.1M_for6_2.2M.json
$PY -m training.plots runs/sprint_type2_from164 docs/img/sprint_type2_from164_curve.png
$PY -m training.plots runs/stop_type2_for6 docs/img/stop_type2_for6_curve.png
# the shipped type-3 and type-4 sprints from the runtime's keyframe start
sprint_screen sprint_type3_from0 18.5M keyframe 200
sprint_screen sprint_type4_from0_v2 8.4M keyframe 200
# session 25: type 4's sprint from type 0's 164.27M on the keyframe start (not shipped: 34/1000 from that start)
for m in 11.9M 12.6M 14.5M 16.3M; do
  for st in placed keyframe; do sprint_screen sprint_type4_from164 $m $st 200; done
done
sprint_screen sprint_type4_from164 12.6M keyframe 1000
$PY -m training.plots runs/sprint_type4_from164 docs/img/sprint_type4_from164_curve.png  # shipped in session 27 at 26.07M
$PY -m training.plots runs/stop_type4_for12 docs/img/stop_type4_for12_curve.png  # in training
# session 26: type 4's sprint on the mixed start (placed and keyframe side by side); its stop is in training
sprint_screen sprint_type4_from164 19.5M placed 1000
for st in placed keyframe; do sprint_screen sprint_type4_from164 21.7M $st 1000; done
for m in 23.2M 25.2M 26.1M; do sprint_screen sprint_type4_from164 $m keyframe 200; done
for st in placed keyframe; do sprint_screen sprint_type4_from164 26.1M $st 1000; done
$BIN/agent-eval stop --sprint-model runs/sprint_type4_from164/sprint_26.1M.onnx --stop-model runs/stop_type4_travel/stop_3.1M.onnx \
    --extents 4.0 --episodes-per-extent 100 --seed 7 --workers 2 --no-progress \
    --out benchmarks/eval_stop_type4_shipped_vs_26.1M_top_seed7.json > /dev/null   # the stop shipped in sessions 19-26 behind it
$BIN/agent-eval stop --sprint-model runs/sprint_type4_from164/sprint_26.1M.onnx --stop-model runs/stop_type4_for26/stop_1.4M.onnx \
    --extents 4.0 --episodes-per-extent 100 --seed 7 --workers 2 --no-progress \
    --out benchmarks/eval_stop_type4_for26_1.4M_vs_26.1M_top_seed7.json > /dev/null   # its own stop (in training)
# session 27: type 4 ships runs/sprint_type4_from164/sprint_26.1M.onnx with runs/stop_type4_for26/stop_4.0M.onnx
S261=runs/sprint_type4_from164/sprint_26.1M.onnx
for m in 4.0M 7.0M; do
  pair_check --sprint-model $S261 --stop-model runs/stop_type4_for26/stop_$m.onnx --sprint-episodes 0 \
      --out benchmarks/check_pair_type4_from164_26.1M_for26_$m.json  # 7.0M fails: 1/10 sprint demos fall
  stop_top $S261 runs/stop_type4_for26/stop_$m.onnx 500 1 eval_stop_type4_for26_${m}_vs_26.1M_top500_seed1
  sweep720 4 for26_$m runs/stop_type4_for26/stop_$m.onnx s27 $S261
done
sprint_screen sprint_type0_std09 169.3M placed 200   # type 0's sprint after an action-std reset to 0.09
# session 28: type 0 ships runs/sprint_type0_std09/sprint_177.5M.onnx with the stop it had (models/stop_type0.onnx)
S177=runs/sprint_type0_std09/sprint_177.5M.onnx
sprint_screen sprint_type0_std09 174.1M placed 200
sprint_screen sprint_type0_std09 177.5M placed 200
sprint_screen sprint_type0_std09 177.5M placed 1000
sprint_screen sprint_type0_std09 177.5M keyframe 1000
stop_top $S177 runs/stop_type0_for153/stop_2.9M.onnx 100 7 eval_stop_type0_shipped_vs_std09_177.5M_top_seed7
pair_check --sprint-model $S177 --stop-model runs/stop_type0_for153/stop_2.9M.onnx --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_std09_177.5M_shipped_stop.json
stop_top $S177 runs/stop_type0_for153/stop_2.9M.onnx 500 1 eval_stop_type0_shipped_vs_std09_177.5M_top500_seed1
sweep720 0 for153_2.9M runs/stop_type0_for153/stop_2.9M.onnx s28 $S177
for t in 10 12 15 18 19 21; do  # the demo stops and stands whenever the clock runs out
  echo "--seconds $t"; $BIN/agent --behavior sprint --seconds $t 2>&1 | grep -E "distance|behaviours"
done > benchmarks/demo_sprint_seconds.txt
P177=runs/stop_type0_for177/stop_1.4M.onnx   # the stop fine-tuned against it (not shipped: 1/10 target demos fall)
for sd in 7 0; do stop_top $S177 $P177 100 $sd eval_stop_type0_for177_1.4M_vs_177.5M_top_seed$sd; done
stop_top $S177 $P177 500 1 eval_stop_type0_for177_1.4M_vs_177.5M_top500_seed1
pair_check --sprint-model $S177 --stop-model $P177 --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_std09_177.5M_for177_1.4M.json
# session 28: type 4's stop resumed 7.01M -> 10.14M at focus_prob 0.35 (not shipped: 3/100 with seed 7, 2 of them sprint falls)
for m in 8.2M 9.2M 10.0M; do
  stop_top $S261 runs/stop_type4_for26/stop_$m.onnx 100 7 eval_stop_type4_for26_${m}_vs_26.1M_top_seed7
done
for m in 8.2M 9.2M; do
  stop_top $S261 runs/stop_type4_for26/stop_$m.onnx 500 1 eval_stop_type4_for26_${m}_vs_26.1M_top500_seed1
  sweep720 4 for26_$m runs/stop_type4_for26/stop_$m.onnx s28 $S261
done
stop_top $S261 runs/stop_type4_for26/stop_9.2M.onnx 100 0 eval_stop_type4_for26_9.2M_vs_26.1M_top_seed0
# session 29: where the sprint's speed comes from (cadence, stride, joints at the speed clamp) along type 0's lineage
$PY benchmarks/gait_limits.py --models runs/sprint_type0_rand/sprint_for_stop.onnx runs/sprint_type0_explore/sprint_{49.5M,90.5M}.onnx \
    runs/sprint_type0_more/sprint_128.9M.onnx runs/sprint_type0_fp10/sprint_153.4M.onnx $S177 \
    --out benchmarks/gait_limits_type0_lineage.json > /dev/null
for m in 3.6M 4.4M 5.2M; do  # runs/stop_type0_for177 resumed (to 4.53M as before, then lr 3e-5, clip 0.1, focus 0.7)
  for sd in 7 0; do stop_top $S177 runs/stop_type0_for177/stop_$m.onnx 100 $sd eval_stop_type0_for177_${m}_vs_177.5M_top_seed$sd; done
done
for m in 3.6M 5.2M; do  # with the lean gate of sessions 13-15: no better
  for sd in 7 0; do
    stop_top $S177 runs/stop_type0_for177/stop_$m.onnx 100 $sd eval_stop_type0_for177_${m}_vs_177.5M_gate26acc0_top_seed$sd \
        --gate-lean-deg 26 --gate-acc-y 0
  done
done
P50=runs/stop_type0_t50   # its fork with the travel price at 50 per m from 5.48M (7.5M shipped as models/stop_type0.onnx)
for m in 6.5M 6.8M 7.5M; do
  for sd in 7 0; do stop_top $S177 $P50/stop_$m.onnx 100 $sd eval_stop_type0_t50_${m}_vs_177.5M_top_seed$sd; done
done
stop_top $S177 $P50/stop_7.5M.onnx 500 1 eval_stop_type0_t50_7.5M_vs_177.5M_top500_seed1
pair_check --sprint-model $S177 --stop-model $P50/stop_7.5M.onnx --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_std09_177.5M_t50_7.5M.json
sweep720 0 t50_7.5M $P50/stop_7.5M.onnx s29 $S177
$PY -m training.plots runs/stop_type0_for177 docs/img/stop_type0_for177_curve.png
$PY -m training.plots $P50 docs/img/stop_type0_t50_curve.png
$PY benchmarks/gait_limits.py --models runs/sprint_type0_c6/sprint_clone.onnx --out benchmarks/gait_limits_type0_c6_clone.json > /dev/null
# session 30: the 6-step lineage. runs/sprint_type0_c6 (fall penalty 10, every randomisation on) decayed to 0.23 m/s by
# 5.0M and was stopped; runs/sprint_type0_c6b restarted from the same gait with the old lineage's first recipe
C6B=runs/sprint_type0_c6b
$PY benchmarks/gait_limits.py --models runs/sprint_type0_c6/sprint_{clone,5.0M}.onnx $C6B/sprint_{1.1M,1.8M,4.1M,7.7M,10.6M,14.4M}.onnx \
    runs/sprint_type0_gait/sprint_for_stop.onnx --out benchmarks/gait_limits_type0_c6_early.json > /dev/null
for m in clone 5.0M; do sprint_screen sprint_type0_c6 $m placed 50; done
for m in 4.1M 7.7M 10.6M 14.4M; do sprint_screen sprint_type0_c6b $m placed 50; done
sprint_screen sprint_type0_gait for_stop placed 50   # the old lineage at 2.92M (its metadata's steps)
$PY -m training.plots runs/sprint_type0_c6 docs/img/sprint_type0_c6_curve.png
for m in 11.2M 12.2M; do  # type 4's stop resumed 10.14M -> 12.32M (focus 0.35): seed 7's one stop fall stays
  for sd in 7 0; do stop_top $S261 runs/stop_type4_for26/stop_$m.onnx 100 $sd eval_stop_type4_for26_${m}_vs_26.1M_top_seed$sd; done
done
$PY -m training.plots runs/stop_type4_for26 docs/img/stop_type4_for26_curve.png
# session 31: runs/sprint_type0_c6b resumed to 17.67M, then forked with the action std reset to 0.15 (runs/sprint_type0_c6x,
# no randomisation, to 32.68M), and from there with every randomisation on (runs/sprint_type0_c6r)
C6X=runs/sprint_type0_c6x
RAND_ALL='{"extra_latency_cycles": 2, "friction_scale": 0.2, "mass_scale": 0.05, "com_offset_m": 0.01, "joint_offset_deg": 1.0, "motor_torque_scale": 0.1, "motor_speed_scale": 0.1, "sensor_noise": 1.0, "vision_drop_prob": 0.1, "beam_noise": true, "heading_deg": 10.0}'
sprint_screen_rand() {  # sprint_screen_rand RUN EXPORT: sprint_screen RUN EXPORT placed 50 with every randomisation on
  $BIN/agent-eval sprint --model runs/$1/sprint_$2.onnx --episodes 50 --seed 0 --start placed $EV \
      --randomize "$RAND_ALL" --out benchmarks/eval_${1}_${2}_placed_50_rand_seed0.json > /dev/null
}
screen_placed() {  # screen_placed OUT.json EPISODES MODEL...: gait limits of runs/RUN/sprint_E.onnx exports, then EPISODES + EPISODES placed
  local out=$1 n=$2; shift 2
  $PY benchmarks/gait_limits.py --models "$@" --out $out > /dev/null
  local m
  for m in "$@"; do sprint_screen $(basename $(dirname $m)) $(basename $m .onnx | sed 's/^sprint_//') placed $n; done
}
screen_exports() {  # screen_exports OUT.json MODEL...: screen_placed with 50 runs, then 50 + 50 randomised
  screen_placed $1 50 "${@:2}"
  local m
  for m in "${@:2}"; do sprint_screen_rand $(basename $(dirname $m)) $(basename $m .onnx | sed 's/^sprint_//'); done
}
C6R=runs/sprint_type0_c6r
$PY benchmarks/gait_limits.py --models $C6B/sprint_14.4M.onnx $C6X/sprint_{22.7M,28.0M,32.7M}.onnx $C6R/sprint_36.8M.onnx \
    --out benchmarks/gait_limits_type0_c6x.json > /dev/null
for m in 22.7M 28.0M 32.7M; do sprint_screen sprint_type0_c6x $m placed 50; done
sprint_screen sprint_type0_c6r 36.8M placed 50
sprint_screen_rand sprint_type0_c6x 32.7M; sprint_screen_rand sprint_type0_c6r 36.8M  # the same 50 + 50, randomised
$PY -m training.plots $C6B docs/img/sprint_type0_c6b_curve.png
$PY -m training.plots $C6X docs/img/sprint_type0_c6x_curve.png
# session 32: runs/sprint_type0_c6r resumed 38.81M -> 61.26M (randomised); its exports, deterministic and randomised
screen_exports benchmarks/gait_limits_type0_c6r.json $C6R/sprint_{42.2M,47.5M,52.7M,57.2M,61.3M}.onnx
$PY benchmarks/bench_randomization.py --model $C6R/sprint_61.3M.onnx --episodes 50 \
    --out benchmarks/randomization_type0_c6r_61.3M.json > /dev/null
# session 33: c6r resumed 62.81M -> 72.53M, then forked with a second action-std reset (0.12) as runs/sprint_type0_c6s
C6S=runs/sprint_type0_c6s
S33="$C6R/sprint_67.2M.onnx $C6R/sprint_71.7M.onnx $C6S/sprint_77.5M.onnx $C6S/sprint_81.6M.onnx $C6S/sprint_86.0M.onnx $C6S/sprint_89.9M.onnx $C6S/sprint_93.4M.onnx $C6S/sprint_96.8M.onnx"
screen_exports benchmarks/gait_limits_type0_c6s.json $S33
$PY -m training.plots $C6R docs/img/sprint_type0_c6r_curve.png
# session 34: c6s resumed 96.78M -> 105.53M, then forked with a fall penalty of 3 as runs/sprint_type0_c6f3 (-> 119.66M, then 123.09M and, in session 35, 123.41M)
C6F3=runs/sprint_type0_c6f3
S34="$C6S/sprint_100.1M.onnx $C6S/sprint_104.9M.onnx $C6F3/sprint_109.2M.onnx $C6F3/sprint_113.0M.onnx $C6F3/sprint_116.7M.onnx $C6F3/sprint_119.7M.onnx"
screen_exports benchmarks/gait_limits_type0_c6f3.json $S34
$PY -m training.plots $C6S docs/img/sprint_type0_c6s_curve.png
# session 35: c6f3's 123.1M export screened, then the shipped lineage resumed: runs/sprint_type0_std09 178.78M -> 195.68M, then 201.39M
STD09=runs/sprint_type0_std09
$PY benchmarks/gait_limits.py --models $C6F3/sprint_123.1M.onnx $STD09/sprint_{182.2M,185.6M,189.4M,192.5M,195.5M,198.8M}.onnx \
    --out benchmarks/gait_limits_type0_session35.json > /dev/null
sprint_screen sprint_type0_c6f3 123.1M placed 50; sprint_screen_rand sprint_type0_c6f3 123.1M
for m in 182.2M 185.6M 189.4M 192.5M 195.5M 198.8M; do sprint_screen sprint_type0_std09 $m placed 200; done
for sd in 0 1; do sprint_screen sprint_type0_std09 192.5M placed 1000 $sd; done  # the fastest, against the shipped 177.5M's 1,000
$PY -m training.plots $C6F3 docs/img/sprint_type0_c6f3_curve.png
$PY -m training.plots $STD09 docs/img/sprint_type0_std09_curve.png
# session 36: std09 forked at 201.39M with 16,384-step rollouts (--n-steps 128) and 1,024-sample minibatches as runs/sprint_type0_b16k (-> 220.87M, then 224.62M)
B16K=runs/sprint_type0_b16k
S36="205.3M 208.8M 212.1M 216.1M 220.9M 224.6M"
screen_placed benchmarks/gait_limits_type0_session36.json 200 $(for m in $S36; do echo $B16K/sprint_$m.onnx; done)
sprint_screen sprint_type0_b16k 216.1M placed 1000 0  # the fewest falls in 200 + 200 with magma above 1.94
$PY -m training.plots $B16K docs/img/sprint_type0_b16k_curve.png
# sessions 37-38: b16k forked at 224.62M with a fall penalty of 15 as runs/sprint_type0_fp15 (-> 228.96M, then 249.91M)
FP15=runs/sprint_type0_fp15
S37="228.4M 234.2M 239.5M 243.8M 248.5M 249.9M"
screen_placed benchmarks/gait_limits_type0_session37.json 200 $(for m in $S37; do echo $FP15/sprint_$m.onnx; done)
for sd in 0 1; do sprint_screen sprint_type0_fp15 234.2M placed 1000 $sd; done  # 0 + 0 in 200 + 200, magma above 1.94
$PY benchmarks/plot_gait_lineages.py --inputs benchmarks/gait_limits_type0_{lineage,c6_early,c6x,c6r,c6s,c6f3,session35,session36,session37}.json \
    --lineage "2.78 Hz lineage (6 policy steps per gait cycle):runs/sprint_type0_c6" \
    --lineage "3.33 Hz lineage (5 steps), shipped:runs/sprint_type0_" \
    --exclude runs/sprint_type0_c6/sprint_5.0M.onnx --out docs/img/sprint_type0_gait_lineages.png > /dev/null
$PY -m training.plots $FP15 docs/img/sprint_type0_fp15_curve.png
# session 38: fp15 forked at 249.91M with the learning rate halved (1.5e-5) as runs/sprint_type0_lr15 (-> 253.88M)
screen_placed benchmarks/gait_limits_type0_lr15.json 200 runs/sprint_type0_lr15/sprint_253.9M.onnx
# session 39: lr15 resumed to 257.89M, forked with tilt_rate_penalty 0.002 as runs/sprint_type0_tilt (-> 268.43M), then
# with heading_penalty 0.5 as runs/sprint_type0_head (-> 275.38M); candidates on 1,000 + 1,000 placed
LR15=runs/sprint_type0_lr15; TILT=runs/sprint_type0_tilt; HEAD=runs/sprint_type0_head
S39="$LR15/sprint_257.4M.onnx $TILT/sprint_261.6M.onnx $TILT/sprint_267.9M.onnx $HEAD/sprint_271.2M.onnx $HEAD/sprint_275.4M.onnx"
$PY benchmarks/gait_limits.py --models $S39 --out benchmarks/gait_limits_type0_session39.json > /dev/null
for m in "sprint_type0_lr15 257.4M" "sprint_type0_tilt 261.6M" "sprint_type0_head 271.2M"; do sprint_screen $m placed 200; done
for sd in 0 1; do sprint_screen sprint_type0_tilt 261.6M placed 1000 $sd; done
for m in "sprint_type0_tilt 267.9M" "sprint_type0_head 271.2M" "sprint_type0_head 275.4M"; do sprint_screen $m placed 1000 0; done
$PY benchmarks/tilt_rate.py $STD09/sprint_177.5M.onnx $LR15/sprint_253.9M.onnx $S39
$PY benchmarks/crab_vs_falls.py benchmarks/eval_sprint_type0_*_1000_seed*.json
$PY -m training.plots $TILT docs/img/sprint_type0_tilt_curve.png
$PY -m training.plots $HEAD docs/img/sprint_type0_head_curve.png
# session 40: fall traces (agent-eval sprint --fall-traces, read by benchmarks/fall_anatomy.py); the head run stopped at
# 276.28M and forked on nominal physics (runs/sprint_type0_nom -> 281.16M), a fall penalty of 50 on that
# (runs/sprint_type0_nomfp -> 285.82M), and an action std of 0.055 on the randomised head run (runs/sprint_type0_headstd)
NOM=runs/sprint_type0_nom; NOMFP=runs/sprint_type0_nomfp; HSTD=runs/sprint_type0_headstd
S40="$NOM/sprint_280.7M.onnx $NOMFP/sprint_284.8M.onnx $HSTD/sprint_279.6M.onnx $HSTD/sprint_283.0M.onnx $HSTD/sprint_286.9M.onnx"
$PY benchmarks/gait_limits.py --models $S40 --out benchmarks/gait_limits_type0_session40.json > /dev/null
fall_screen() {  # fall_screen MODEL OUT_NAME: 1,000 + 1,000 placed, seed 0, with fall traces, then their anatomy
  $BIN/agent-eval sprint --model $1 --episodes 1000 --seed 0 --start placed --fall-traces $EV --out benchmarks/eval_sprint_type0_$2.json > /dev/null
}
fall_screen runs/sprint_type0_std09/sprint_177.5M.onnx shipped_177.5M_placed_1000_seed0_falls
fall_screen $HEAD/sprint_275.4M.onnx head_275.4M_placed_1000_seed0_falls
for m in "nom 280.7M" "nomfp 284.8M" "headstd 279.6M" "headstd 283.0M" "headstd 286.9M"; do set -- $m; fall_screen runs/sprint_type0_$1/sprint_$2.onnx ${1}_${2}_placed_1000_seed0; done
for f in shipped_177.5M_placed_1000_seed0_falls:shipped_177.5M head_275.4M_placed_1000_seed0_falls:head_275.4M \
         nom_280.7M_placed_1000_seed0:nom_280.7M nomfp_284.8M_placed_1000_seed0:nomfp_284.8M \
         headstd_279.6M_placed_1000_seed0:headstd_279.6M headstd_283.0M_placed_1000_seed0:headstd_283.0M \
         headstd_286.9M_placed_1000_seed0:headstd_286.9M; do
  $PY benchmarks/fall_anatomy.py benchmarks/eval_sprint_type0_${f%%:*}.json --out benchmarks/fall_anatomy_type0_${f##*:}.json > /dev/null
done
$PY benchmarks/fall_anatomy.py benchmarks/eval_sprint_type0_head_275.4M_placed_1000_seed0_falls.json --plot docs/img/fall_anatomy_type0_head_275.4M.png > /dev/null
RAND='{"extra_latency_cycles": 2, "friction_scale": 0.2, "mass_scale": 0.05, "com_offset_m": 0.01, "joint_offset_deg": 1.0, "motor_torque_scale": 0.1, "motor_speed_scale": 0.1, "sensor_noise": 1.0, "vision_drop_prob": 0.1, "beam_noise": true, "heading_deg": 10.0}'
for m in "std09 177.5M" "head 275.4M" "nomfp 284.8M" "headstd 283.0M"; do set -- $m
  $BIN/agent-eval sprint --model runs/sprint_type0_$1/sprint_$2.onnx --episodes 200 --seed 0 --randomize "$RAND" $EV \
      --out benchmarks/eval_sprint_type0_${1}_${2}_placed_200_rand_seed0.json > /dev/null
done
$PY -m training.plots $NOM docs/img/sprint_type0_nom_curve.png
$PY -m training.plots $HSTD docs/img/sprint_type0_headstd_curve.png
# session 41: headstd resumed to 294.03M; the action-mean ensemble of three of its exports (training.ensemble) and a
# weight average of the same three, against the shipped sprint on three seeds; the shipped stop behind the ensemble
ENS=runs/ensembles/sprint_type0_headstd_ens3.onnx
$PY -m training.ensemble $ENS $HSTD/sprint_279.6M.onnx $HSTD/sprint_283.0M.onnx $HSTD/sprint_286.9M.onnx --measure-bias 50 > /dev/null 2>&1
$PY -m training.ensemble runs/ensembles/sprint_type0_head_headstd_ens5.onnx $HEAD/sprint_271.2M.onnx $HEAD/sprint_275.4M.onnx \
    $HSTD/sprint_279.6M.onnx $HSTD/sprint_283.0M.onnx $HSTD/sprint_286.9M.onnx --measure-bias 50 > /dev/null 2>&1
$PY benchmarks/gait_limits.py --models $ENS $HSTD/sprint_294.0M.onnx --out benchmarks/gait_limits_type0_session41.json > /dev/null
for sd in 0 1 2; do
  $BIN/agent-eval sprint --model $ENS --episodes 1000 --seed $sd --start placed --fall-traces $EV --out benchmarks/eval_sprint_type0_ens3c_headstd_placed_1000_seed$sd.json > /dev/null
done
for sd in 1 2; do
  $BIN/agent-eval sprint --model runs/sprint_type0_std09/sprint_177.5M.onnx --episodes 1000 --seed $sd --start placed --fall-traces $EV --out benchmarks/eval_sprint_type0_shipped_177.5M_placed_1000_seed$sd.json > /dev/null
done
for m in "$ENS ens3c_headstd" "runs/sprint_type0_std09/sprint_177.5M.onnx shipped_177.5M"; do set -- $m
  $BIN/agent-eval sprint --model $1 --episodes 200 --seed 1 --randomize "$RAND" $EV --out benchmarks/eval_sprint_type0_$2_placed_200_rand_seed1.json > /dev/null
done
$BIN/agent-eval sprint --model $ENS --episodes 200 --seed 0 --randomize "$RAND" $EV --out benchmarks/eval_sprint_type0_ens3c_headstd_placed_200_rand_seed0.json > /dev/null
$BIN/agent-eval sprint --model $ENS --episodes 1000 --seed 0 --start keyframe $EV --out benchmarks/eval_sprint_type0_ens3c_headstd_keyframe_1000_seed0.json > /dev/null
$BIN/agent-eval sprint --model runs/ensembles/sprint_type0_head_headstd_ens5.onnx --episodes 1000 --seed 0 --start placed --fall-traces $EV --out benchmarks/eval_sprint_type0_ens5_head_headstd_placed_1000_seed0.json > /dev/null
fall_screen $HSTD/sprint_294.0M.onnx headstd_294.0M_placed_1000_seed0
pair_check --sprint-model $ENS --stop-model runs/stop_type0_t50/stop_7.5M.onnx --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_ens3c_headstd_t50_7.5M.json > /dev/null
$PY benchmarks/weight_average.py runs/soups/headstd_soup3.onnx $HSTD/sprint_279.6M.onnx $HSTD/sprint_283.0M.onnx $HSTD/sprint_286.9M.onnx
$PY -m training.orientation_bias runs/soups/headstd_soup3.onnx --episodes 50 --write > /dev/null 2>&1
$BIN/agent-eval sprint --model runs/soups/headstd_soup3.onnx --episodes 1000 --seed 0 --start placed --fall-traces $EV --out benchmarks/eval_sprint_type0_soup_headstd3_placed_1000_seed0.json > /dev/null
for sd in 0 1 2; do $PY benchmarks/fall_anatomy.py benchmarks/eval_sprint_type0_ens3c_headstd_placed_1000_seed$sd.json \
    --out benchmarks/fall_anatomy_type0_ens3c_headstd_seed$sd.json > /dev/null; done
for sd in 1 2; do $PY benchmarks/fall_anatomy.py benchmarks/eval_sprint_type0_shipped_177.5M_placed_1000_seed$sd.json \
    --out benchmarks/fall_anatomy_type0_shipped_177.5M_seed$sd.json > /dev/null; done
$PY -m training.plots $HSTD docs/img/sprint_type0_headstd_curve.png
$PY -m training.plots runs/stop_type0_forens docs/img/stop_type0_forens_curve.png
for m in 1.3M 2.8M 4.3M; do for sd in 7 0; do
  $BIN/agent-eval stop --sprint-model $ENS --stop-model runs/stop_type0_forens/stop_$m.onnx --extents 4.0 --episodes-per-extent 100 \
      --seed $sd $EV --out benchmarks/eval_stop_type0_forens_${m}_vs_ens3_top_seed$sd.json > /dev/null
done; done
pair_check --sprint-model $ENS --stop-model runs/stop_type0_forens/stop_2.8M.onnx --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_ens3c_headstd_forens_2.8M.json > /dev/null
# session 42: the shipped stop re-tuned against the ensemble (forens 4.31M) checked; stops from 12 and 13.5 s of sprint
# (the 20-s demo's field-end stop); forens_t100 probed (top speed seeds 7 and 0, 13.5 s); the pair shipped since (models/)
# and the pair before with seeded demos
F43=runs/stop_type0_forens/stop_4.3M.onnx; T100=runs/stop_type0_forens_t100
pair_check --sprint-model $ENS --stop-model $F43 --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_ens3c_headstd_forens_4.3M.json > /dev/null
pair_check --sprint-model $ENS --stop-model $F43 --sprint-episodes 0 --demos-only \
    --out benchmarks/check_pair_type0_ens3c_headstd_forens_4.3M_seeded_demos.json > /dev/null
pair_check --sprint-model runs/sprint_type0_std09/sprint_177.5M.onnx --stop-model runs/stop_type0_t50/stop_7.5M.onnx \
    --sprint-episodes 0 --demos-only --out benchmarks/check_pair_type0_177.5M_t50_7.5M_seeded_demos.json > /dev/null
for x in 12 13.5; do
  $BIN/agent-eval stop --sprint-model $ENS --stop-model $F43 --extents $x --episodes-per-extent 100 --seed 0 $EV \
      --out benchmarks/eval_stop_type0_forens_4.3M_vs_ens3_${x}s_seed0.json > /dev/null
done
$BIN/agent-eval stop --sprint-model runs/sprint_type0_std09/sprint_177.5M.onnx --stop-model runs/stop_type0_t50/stop_7.5M.onnx \
    --extents 13.5 --episodes-per-extent 100 --seed 0 $EV --out benchmarks/eval_stop_type0_177.5M_t50_7.5M_13.5s_seed0.json > /dev/null
for m in 2.1M 2.9M 4.0M 4.2M 5.0M 6.1M; do
  for sd in 7 0; do
    $BIN/agent-eval stop --sprint-model $ENS --stop-model $T100/stop_$m.onnx --extents 4.0 --episodes-per-extent 100 --seed $sd $EV \
        --out benchmarks/eval_stop_type0_forens_t100_${m}_vs_ens3_top_seed$sd.json > /dev/null
  done
  $BIN/agent-eval stop --sprint-model $ENS --stop-model $T100/stop_$m.onnx --extents 13.5 --episodes-per-extent 100 --seed 0 $EV \
      --out benchmarks/eval_stop_type0_forens_t100_${m}_vs_ens3_13.5s_seed0.json > /dev/null
done
pair_check --sprint-model $ENS --stop-model $T100/stop_4.0M.onnx --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_ens3c_headstd_forens_t100_4.0M.json > /dev/null
pair_check --sprint-model $ENS --stop-model $T100/stop_4.0M.onnx --sprint-episodes 0 --demos-only \
    --out benchmarks/check_pair_type0_ens3c_headstd_forens_t100_4.0M_seeded_demos.json > /dev/null
pair_check --sprint-model $ENS --stop-model $T100/stop_6.1M.onnx --sprint-episodes 0 \
    --out benchmarks/check_pair_type0_ens3c_headstd_forens_t100_6.1M.json > /dev/null
pair_check --sprint-model models/sprint_type0.onnx --stop-model models/stop_type0.onnx --sprint-episodes 0 \
    --demos-only --out benchmarks/check_pair_shipped_demos_round2.json > /dev/null
$BIN/agent-eval stop --sprint-model models/sprint_type0.onnx --stop-model models/stop_type0.onnx --extents 4.0 \
    --episodes-per-extent 500 --seed 1 $EV --out benchmarks/eval_stop_type0_top_seed1_500.json > /dev/null
$PY -m training.plots $T100 docs/img/stop_type0_forens_t100_curve.png
echo done
