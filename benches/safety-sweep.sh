#!/usr/bin/env bash
# Generated swarms among generated obstacles with collision avoidance on: for each size, seeds
# 1-8, in the plane (a third of the followers differential drives) and in space, 20 s at 1 kHz,
# agents/3 obstacles on the followers' way. Prints the table of docs/BENCHMARKS.md,
# "Collision avoidance". About 3 minutes after the build on a 2-core machine.
#   benches/safety-sweep.sh [sizes...]    # default: 32 64 128
set -euo pipefail
cd "$(dirname "$0")/.."
sizes="${*:-32 64 128}"
cargo build --release -p orchestrator --quiet
bin=target/release/orchestrator
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for dim in 2 3; do
  for n in $sizes; do
    for seed in 1 2 3 4 5 6 7 8; do
      f="$work/$dim-$n-$seed"
      "$bin" generate --agents "$n" --seed "$seed" --dimension "$dim" --obstacles $((n / 3)) \
        --duration-s 20 --out "$f.toml" >/dev/null
      "$bin" sim "$f.toml" --out "$f" --no-plots -q >/dev/null
    done
  done
done
python3 - "$work" $sizes <<'PY'
import json, sys
work, sizes = sys.argv[1], sys.argv[2:]
print("| dimension | agents | obstacles | runs | runs that broke the radius | braking agent-ticks per run | closest pair (m) | closest to an obstacle (m) | runs that lost rigidity |")
print("|---|---|---|---|---|---|---|---|---|")
for dim in ["2", "3"]:
    for n in sizes:
        rs = [json.load(open(f"{work}/{dim}-{n}-{seed}/report.json")) for seed in range(1, 9)]
        s = [r["safety"] for r in rs]
        broke = sum(1 for x in s if x["violation_ticks"] or x["obstacle_violation_ticks"])
        brakes = [x["brakes"] for x in s]
        print(f"| {'plane' if dim == '2' else 'space'} | {n} | {int(n) // 3} | {len(rs)} | {broke} "
              f"| {min(brakes)}-{max(brakes)} | {min(x['min_distance'] for x in s):.4f} "
              f"| {min(x['min_obstacle_distance'] for x in s):.4f} "
              f"| {sum(1 for r in rs if r['rigidity_lost_intervals'])} |")
PY
