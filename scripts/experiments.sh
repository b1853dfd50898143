#!/usr/bin/env bash
# Runs the named experiment grids of docs/results.md, two runs at a time, then builds
# the summary tables and figures.
#
#   scripts/experiments.sh [--quick] [--root DIR] [--jobs N] [EXPERIMENT ...]
#
# Experiments: paper per_vs_uer beta0 reward observation best (default: all).
# Each run: train into DIR/<experiment>/<variant>/seed<k>/, then eval its best.pt on
# the same 5000 evaluation episodes (eval.json there). Finished runs (eval.json
# present) are skipped, so an interrupted grid continues where it stopped.
# --quick: one seed, tiny budgets: a smoke test of the whole pipeline.
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0
root=runs/experiments
jobs=2
exps=()
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) quick=1 ;;
    --root) root=$2; shift ;;
    --jobs) jobs=$2; shift ;;
    -h|--help) sed -n 2,13p "$0"; exit 0 ;;
    *) exps+=("$1") ;;
  esac
  shift
done
[ ${#exps[@]} -gt 0 ] || exps=(paper per_vs_uer beta0 reward observation best)

if [ $quick = 1 ]; then
  seeds=(1)
  budget=(--set training.episodes=12 --set training.heldout_every=6 --set training.heldout_episodes=10
          --set env.max_steps=150 --set agent.warmup_steps=200 --set env.num_envs=4)
  eval_eps=40
else
  seeds=(1 2 3)
  budget=()
  eval_eps=5000
fi

cargo build --release --quiet
bin=target/release/uavroute
mkdir -p "$root"

# variant lines: experiment|variant|config|overrides (space separated key=value).
# Variants equal to the default config share the runs of `best/default`.
variants() {
  case "$1" in
    paper) echo "paper|paper|configs/paper.yaml|" ;;
    per_vs_uer) echo "per_vs_uer|PER|configs/default.yaml|"
                echo "per_vs_uer|UER|configs/default.yaml|replay.kind=uniform" ;;
    beta0) for b in 0.2 0.4 0.6 0.8 1.0; do echo "beta0|beta0=$b|configs/default.yaml|replay.beta0=$b"; done ;;
    reward) echo "reward|paper|configs/default.yaml|reward.shaping=paper"
            echo "reward|centered|configs/default.yaml|" ;;
    observation) echo "observation|paper|configs/default.yaml|observation.encoding=paper"
                 echo "observation|relative|configs/default.yaml|" ;;
    best) echo "best|default|configs/default.yaml|" ;;
    *) echo "experiments.sh: unknown experiment '$1' (paper per_vs_uer beta0 reward observation best)" >&2; exit 2 ;;
  esac
}

manifest="$root/manifest.tsv"
: > "$manifest.new"
jobs_file=$(mktemp)
for e in "${exps[@]}"; do
  variants "$e" | while IFS='|' read -r exp var cfg sets; do
    for s in "${seeds[@]}"; do
      if [ "$cfg" = configs/default.yaml ] && [ -z "$sets" ]; then dir="$root/best/default/seed$s"; else dir="$root/$exp/${var//=/_}/seed$s"; fi
      printf '%s\t%s\t%s\t%s\n' "$exp" "$var" "$s" "$dir" >> "$manifest.new"
      printf '%s|%s|%s|%s\n' "$dir" "$cfg" "$s" "$sets" >> "$jobs_file"
    done
  done
done
mv "$manifest.new" "$manifest"

run_one() {
  IFS='|' read -r dir cfg seed sets <<< "$1"
  [ -f "$dir/eval.json" ] && return 0
  args=(--config "$cfg" --set "seed=$seed")
  for kv in $sets; do args+=(--set "$kv"); done
  "$bin" train --quiet --force --out "$dir" "${args[@]}" "${budget[@]}" > "$dir.train.log" 2>&1 || { mkdir -p "$dir"; cat "$dir.train.log" >&2; return 1; }
  mv "$dir.train.log" "$dir/train.log"
  "$bin" eval --policy "$dir/best.pt" --episodes "$eval_eps" --out "$dir/eval.json" --set "logging.runs_dir=$root" > "$dir/eval.log" 2>&1
  echo "done $dir"
}
export -f run_one
export bin eval_eps root
export budget_str="${budget[*]}"
# Arrays do not cross `export`; rebuild budget inside the worker from the string.
run_wrapped() { read -r -a budget <<< "$budget_str"; run_one "$1"; }
export -f run_wrapped
for d in $(cut -d'|' -f1 "$jobs_file" | sort -u); do mkdir -p "$(dirname "$d")"; done
sort -u "$jobs_file" | xargs -d '\n' -P "$jobs" -I{} bash -c 'run_wrapped "$@"' _ {}
rm -f "$jobs_file"

# The baselines on the same evaluation episodes.
for b in pursuit random; do
  [ -f "$root/baselines/$b.json" ] || "$bin" eval --policy "$b" --episodes "$eval_eps" --out "$root/baselines/$b.json" --set "logging.runs_dir=$root" > /dev/null
done

.venv/bin/python scripts/summarize.py "$root" --img "$root/img"
