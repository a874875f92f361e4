#!/usr/bin/env bash
# Real time over processes by swarm size and rate: `orchestrator bench` of a generated swarm
# (projection solver, grouped agent processes, default scheduling) at each size and rate, one
# run each, printed as the table of docs/BENCHMARKS.md, "Real time by size and rate". Every
# latency figure stands beside the platform floor probed in the same run.
#   benches/scale-table.sh [seconds] [sizes...]   # default: 10 s; 8 64 256 1024 4096 10000
# About 6 minutes after the build on a 2-core machine at the default sizes.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-10}"
shift || true
sizes="${*:-8 64 256 1024 4096 10000}"
cargo build --release --workspace --quiet
bin=target/release/orchestrator
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for n in $sizes; do
  "$bin" generate --agents "$n" --seed 1 --out "$work/swarm-$n.toml" >/dev/null
  for rate in 100 1000; do
    # A run that fails its real-time checks still writes bench.json: the table shows why.
    "$bin" bench "$work/swarm-$n.toml" --variants projection --rate-hz "$rate" \
      --duration-s "$seconds" --out "$work/bench-$n-$rate" >/dev/null 2>&1 || true
  done
done
python3 - "$work" "$seconds" $sizes <<'PY'
import json, os, sys
work, seconds, sizes = sys.argv[1], sys.argv[2], sys.argv[3:]
first = None
rows = []
for n in sizes:
    for rate in ["100", "1000"]:
        path = os.path.join(work, f"bench-{n}-{rate}", "bench.json")
        if not os.path.exists(path):
            rows.append(f"| {n} | {rate} Hz | (the run did not finish: no bench.json) | | | | | | | | |")
            continue
        b = json.load(open(path))
        first = first or b
        r = b["rows"][-1]
        served = r["ticks"] - r["coasted_ticks"]
        agent_ticks = served * r["agents"]
        rows.append(
            f"| {n} | {rate} Hz | {r['agent_processes']} | {served} of {r['ticks']} "
            f"| {r['deadline_misses']} of {agent_ticks}: runtime {r['runtime_misses']}, platform {r['platform_misses']}, controller {r['controller_misses']} "
            f"| {r['ticks_missed_pct']:.2f} % / {r['floor_late_pct']:.2f} % "
            f"| {r['tick_p50_us']:.0f} / {r['tick_p99_us']:.0f} "
            f"| {r['floor_p50_us']:.0f} / {r['floor_p99_us']:.0f} "
            f"| {r['physics_cpu_pct_of_one_core']:.0f} % ({r['cpu_pct_of_one_core']:.0f} % all) "
            f"| {r['startup_s']:.2f} s | {r['physics_peak_rss_mib']:.0f} MiB "
            f"| {r['frames_not_recorded']} of {r['ticks']} |")
if first:
    m = first["machine"]
    print(f"Machine: {m['cpu']}, {m['cores']} cores, Linux {m['kernel']}; {seconds} s per run; "
          f"`benches/scale-table.sh {seconds} {' '.join(sizes)}`.")
    print()
print("| agents | rate | agent processes | ticks served (not coasted) | agent-ticks missed: by cause | ticks with a miss / floor's late periods | tick p50 / p99 (us) | floor p50 / p99 (us) | physics CPU (all processes) | start-up | physics peak memory | frames not recorded |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
print("\n".join(rows))
PY
