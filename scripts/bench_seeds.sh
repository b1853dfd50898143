#!/usr/bin/env bash
# Seeds as a batch (docs/performance.md, "Seeds as a batch"): the default config's wall
# time for S seeds in one process (`train --seeds 1-S`) against one seed's single run
# and two single runs at a time (both cores), interleaved in one loop (this VM's speed
# drifts). SEEDS picks the batch sizes (default "1 4 16"; add 64 for the long one),
# CONFIG the recipe. Prints one row per S; the learner-only floor is
# `cargo bench --bench agent -- stacked_step`.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/uavroute
config=${CONFIG:-configs/default.yaml}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
secs() { /usr/bin/time -f %e "$@" 2>&1 >/dev/null | tail -1; }
printf "%-4s %10s %10s %10s %12s %14s %16s\n" S "batch s" "one seed s" "two at once s" "batch / one" "S sequential s" "S two-at-once s"
for s in ${SEEDS:-1 4 16}; do
  one=$(secs $bin train --quiet --force --config "$config" --set seed=1 --out "$out/one")
  pair=$(secs bash -c "$bin train --quiet --force --config $config --set seed=1 --out $out/p1 >/dev/null &
                       $bin train --quiet --force --config $config --set seed=2 --out $out/p2 >/dev/null; wait")
  batch=$(secs $bin train --quiet --force --config "$config" --seeds "1-$s" --out "$out/b$s")
  awk -v s="$s" -v b="$batch" -v o="$one" -v p="$pair" 'BEGIN {
    printf "%-4d %10.1f %10.1f %10.1f %12.2f %14.1f %16.1f\n", s, b, o, p, b / o, s * o, (s / 2 < 1 ? 1 : s / 2) * p }'
done
