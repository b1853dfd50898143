#!/usr/bin/env bash
# Seeds as a batch (docs/performance.md, "Seeds as a batch"): the default config's wall
# time for S seeds in one process (`train --seeds 1-S`) against one seed's single run
# and two single runs at a time (both cores), interleaved in one loop (this VM's speed
# drifts). SEEDS picks the batch sizes (default "1 4 16"; add 64 for the long one),
# CONFIG the recipe. Prints one row per S. "floor s" is the learner and replay alone:
# the batch's gradient steps times the per-seed cost of one stacked step measured by
# `cargo bench --bench agent -- stacked_step` (read from target/criterion; "-" until
# that bench has run for this S).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/uavroute
config=${CONFIG:-configs/default.yaml}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
secs() { /usr/bin/time -f %e "$@" 2>&1 >/dev/null | tail -1; }
floor() {  # $1 S, $2 batch folder
  python3 - "$1" "$2" <<'PY'
import json, pathlib, sys
s, batch = int(sys.argv[1]), pathlib.Path(sys.argv[2])
est = pathlib.Path(f"target/criterion/stacked_step/{s}/new/estimates.json")
if not est.is_file():
    print("-"); sys.exit()
ns = json.loads(est.read_text())["median"]["point_estimate"]
steps = sum(r["summary"]["grad_steps"] for r in json.loads((batch / "summary.json").read_text())["seeds"])
print(f"{steps * ns / s * 1e-9:.1f}")
PY
}
printf "%-4s %10s %10s %10s %12s %14s %16s %8s\n" S "batch s" "one seed s" "two at once s" "batch / one" "S sequential s" "S two-at-once s" "floor s"
for s in ${SEEDS:-1 4 16}; do
  one=$(secs $bin train --quiet --force --config "$config" --set seed=1 --out "$out/one")
  pair=$(secs bash -c "$bin train --quiet --force --config $config --set seed=1 --out $out/p1 >/dev/null &
                       $bin train --quiet --force --config $config --set seed=2 --out $out/p2 >/dev/null; wait")
  batch=$(secs $bin train --quiet --force --config "$config" --seeds "1-$s" --out "$out/b$s")
  f=$(floor "$s" "$out/b$s")
  awk -v s="$s" -v b="$batch" -v o="$one" -v p="$pair" -v f="$f" 'BEGIN {
    printf "%-4d %10.1f %10.1f %10.1f %12.2f %14.1f %16.1f %8s\n", s, b, o, p, b / o, s * o, (s / 2 < 1 ? 1 : s / 2) * p, f }'
done
