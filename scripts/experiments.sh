#!/usr/bin/env bash
# Runs the experiments of docs/results.md as Ray Tune sweeps (one sweep file per
# experiment in configs/sweeps/, run by scripts/sweep.py), evaluates the baselines on
# the same evaluation episodes, then builds the summary tables and figures.
#
#   scripts/experiments.sh [--quick] [--root DIR] [--cpus N] [--address ADDR] [EXPERIMENT ...]
#
# Experiments: paper per_vs_uer beta0 reward observation best (default: all).
# Each trial trains into DIR/<experiment>/<trial>/run/ and evaluates its best.pt on the
# same 5000 evaluation episodes (eval.json there). A sweep that already exists is
# resumed (scripts/sweep.py --resume): finished trials are kept, unfinished ones
# continue, so an interrupted grid carries on where it stopped.
# --cpus: CPUs of the embedded Ray (default: all); --address: run on a Ray cluster.
# --quick: one seed, tiny budgets: a smoke test of the whole pipeline.
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0
root=runs/experiments
ray_args=()
exps=()
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) quick=1 ;;
    --root) root=$2; shift ;;
    --cpus) ray_args+=(--num-cpus "$2"); shift ;;
    --address) ray_args+=(--address "$2"); shift ;;
    -h|--help) sed -n 2,15p "$0"; exit 0 ;;
    *) exps+=("$1") ;;
  esac
  shift
done
[ ${#exps[@]} -gt 0 ] || exps=(paper per_vs_uer beta0 reward observation best)
for e in "${exps[@]}"; do
  [ -f "configs/sweeps/$e.yaml" ] || { echo "experiments.sh: unknown experiment '$e' (paper per_vs_uer beta0 reward observation best)" >&2; exit 2; }
done

if [ $quick = 1 ]; then
  budget=(--seeds 1 --eval-episodes 40 --set training.episodes=12 --set training.heldout_every=6
          --set training.heldout_episodes=10 --set env.max_steps=150 --set agent.warmup_steps=200
          --set env.num_envs=4)
  eval_eps=40
else
  budget=()
  eval_eps=5000
fi

cargo build --release --quiet
bin=target/release/uavroute
mkdir -p "$root"
status=0
for e in "${exps[@]}"; do
  args=("configs/sweeps/$e.yaml" --root "$root" "${ray_args[@]}" "${budget[@]}")
  [ -f "$root/$e/tuner.pkl" ] && args+=(--resume)
  .venv/bin/python scripts/sweep.py "${args[@]}" > "$root/$e.log" 2>&1 || {
    status=$?; echo "experiments.sh: sweep $e exited with $status (log: $root/$e.log)" >&2; }
  echo "sweep $e: $root/$e/table.md"
done
: > "$root/manifest.tsv"
for e in "${exps[@]}"; do cat "$root/$e/manifest.tsv" >> "$root/manifest.tsv"; done

# The baselines on the same evaluation episodes.
for b in pursuit random; do
  [ -f "$root/baselines/$b.json" ] || "$bin" eval --policy "$b" --episodes "$eval_eps" --out "$root/baselines/$b.json" --set "logging.runs_dir=$root" > /dev/null
done

.venv/bin/python scripts/summarize.py "$root" --img "$root/img"
exit $status
