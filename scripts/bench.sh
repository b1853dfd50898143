#!/usr/bin/env bash
# Regenerates the figures of docs/performance.md on this machine:
# criterion benchmarks (env batch, critic inference, replay, learner step) and
# end-to-end training throughput at num_envs 1, 8, 64 (learning on, K = 4, k = 64), and
# S seeds in one process against single runs (docs/seeds.md; SEEDS, default 1 4 16 64).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh > /dev/null
cargo build --release --quiet
echo "== criterion (medians in target/criterion/*/new/estimates.json)"
cargo bench --bench env_batch 2>/dev/null | grep -E "^env_batch_step|thrpt:" || true
cargo bench --bench agent 2>/dev/null | grep -E "^(critic_greedy|replay|learner_step|stacked_step)|time:|thrpt:" || true
echo "== train throughput (100k env steps after a 2000-step warm-up; held-out evaluation off; median of ${REPEATS:=3} runs)"
out=$(mktemp -d)
for n in 1 8 64; do
  for r in $(seq "$REPEATS"); do
    target/release/uavroute train --quiet --force --out "$out/n$n" \
      --set env.num_envs=$n --set training.max_env_steps=100000 --set training.episodes=1000000 \
      --set training.heldout_every=0 --set training.checkpoint_every=1000000 | sed -n 2p
  done | sort -t'|' -k5 -n | sed -n "$(( (REPEATS + 1) / 2 ))p" | sed "s/^/num_envs=$n: /"
done
rm -rf "$out"
echo "== decision latency of every shipped policy, one run (p50 / p99 / max, µs; behind its filter and its network alone)"
for m in default walls wind approach approach_wind route route_zones zones f16; do
  p=models/$m/policy.pt
  [ -f "$p" ] || continue
  target/release/uavroute eval --policy "$p" --episodes 200 --no-reference --out "$(mktemp -d)/eval.json" \
    | awk -v m="$m" '/^latency p50/ {p50=$0} /^latency p99/ {p99=$0} /^latency max/ {mx=$0}
        END {gsub(/ +/, " ", p50); gsub(/ +/, " ", p99); gsub(/ +/, " ", mx); print m ": " p50 " | " p99 " | " mx}'
done
echo "== seeds as a batch (docs/seeds.md): S seeds in one process against single runs, interleaved"
SEEDS="${SEEDS:-1 4 16 64}" scripts/bench_seeds.sh
echo "== JSBSim: a 120 Hz frame, fdm.run() alone against the autopilot (docs/jsbsim.md)"
.venv/bin/python scripts/bench_jsbsim.py
