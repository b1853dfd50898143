#!/usr/bin/env bash
# Regenerates the figures of docs/performance.md on this machine:
# criterion benchmarks (env batch, critic inference, replay, learner step) and
# end-to-end training throughput at num_envs 1, 8, 64 (learning on, K = 4, k = 64).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh > /dev/null
cargo build --release --quiet
echo "== criterion (medians in target/criterion/*/new/estimates.json)"
cargo bench --bench env_batch 2>/dev/null | grep -E "^env_batch_step|thrpt:" || true
cargo bench --bench agent 2>/dev/null | grep -E "^(critic_greedy|replay|learner_step)|time:|thrpt:" || true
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
echo "== decision latency and batched inference through eval (best.pt of the shipped model)"
if [ -f models/default/best.pt ]; then
  target/release/uavroute eval --policy models/default/best.pt --episodes 1000 --no-reference --out "$(mktemp -d)/eval.json" | grep -E "latency|batched"
fi
