#!/usr/bin/env bash
# Soak test (not a CI test): trains for DURATION seconds (default 3600) with an
# unbounded episode budget and records resident memory every INTERVAL seconds.
#
#   scripts/soak.sh [DURATION] [INTERVAL] [OUT_DIR]
#
# Writes OUT_DIR/rss.csv (elapsed_s, rss_kib, episodes logged) and prints the RSS
# once the replay memory is full against the RSS at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
duration=${1:-3600}
interval=${2:-10}
out=${3:-runs/soak}
cargo build --release --quiet
rm -rf "$out"
mkdir -p "$(dirname "$out")"
target/release/uavroute train --quiet --out "$out" \
  --set training.episodes=100000000 --set training.checkpoint_every=2000 > /dev/null 2>&1 &
pid=$!
trap 'kill -INT $pid 2>/dev/null || true' EXIT
sleep 1
echo "elapsed_s,rss_kib,episodes" > "$out.rss.csv"
start=$(date +%s)
while kill -0 $pid 2>/dev/null; do
  now=$(( $(date +%s) - start ))
  rss=$(awk '/VmRSS/ {print $2}' /proc/$pid/status 2>/dev/null || echo 0)
  eps=$(( $(wc -l < "$out/episodes.csv" 2>/dev/null || echo 1) - 1 ))
  echo "$now,$rss,$eps" >> "$out.rss.csv"
  [ "$now" -ge "$duration" ] && break
  sleep "$interval"
done
kill -INT $pid 2>/dev/null || true
wait $pid || true
trap - EXIT
mv "$out.rss.csv" "$out/rss.csv"
python3 - "$out/rss.csv" <<'PY'
import csv, sys
rows = [r for r in csv.DictReader(open(sys.argv[1]))]
rss = [(int(r["elapsed_s"]), int(r["rss_kib"])) for r in rows if int(r["rss_kib"]) > 0]
# The memory (10^4 transitions by default) fills in the first seconds; compare the
# first sample after one minute with the last.
base = next((v for t, v in rss if t >= 60), rss[0][1])
last = rss[-1][1]
print(f"samples {len(rss)}, duration {rss[-1][0]} s, episodes {rows[-1]['episodes']}")
print(f"RSS after 1 min {base / 1024:.1f} MiB, at the end {last / 1024:.1f} MiB, max {max(v for _, v in rss) / 1024:.1f} MiB, change {100 * (last - base) / base:+.1f}%")
PY
