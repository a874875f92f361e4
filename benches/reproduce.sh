#!/usr/bin/env bash
# Regenerates the summary table at the top of docs/BENCHMARKS.md on this machine.
#   benches/reproduce.sh quick   # about 8 minutes after the build: short runs, 8 and 1 024 agents, the link secured and not
#   benches/reproduce.sh full    # about 22 minutes: longer runs, up to 10 000 agents
# Then the table of real time by swarm size and rate (benches/scale-table.sh).
# Needs a release build (it runs `cargo build --release` first) and python3 to read the JSON.
# Every latency figure stands beside the platform floor measured in the same run.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-quick}"
case "$mode" in
  quick) bench_s=10; sizes="64 1024"; sim_s=2; scale="5 8 1024" ;;
  full) bench_s=30; sizes="64 1024 10000"; sim_s=10; scale="10 8 64 256 1024 4096 10000" ;;
  *) echo "usage: $0 [quick|full]" >&2; exit 2 ;;
esac
cargo build --release --workspace --quiet
bin=target/release/orchestrator
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')
echo "Machine: $cpu, $(nproc) cores, Linux $(uname -r); $(date -u +%Y-%m-%d); mode $mode."
echo
echo "| figure | value | beside | command |"
echo "|---|---|---|---|"

# The paper's cases against the paper's qualitative results.
for c in i ii iii; do
  "$bin" sim "scenarios/paper-case-$c.toml" --out "$work/case-$c" --no-plots -q >/dev/null
  python3 - "$work/case-$c/report.json" "$c" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); c = sys.argv[2]
lost = len(r["rigidity_lost_intervals"]); breaks = len(r["reference_link_breaks"])
anchor = {"i": "paper: rigid, no breaks", "ii": "paper: rigidity lost (maintenance off)",
          "iii": "paper: rigidity kept (maintenance on)"}[c]
print(f"| case ({c}): final formation error, min log10 det B_ff, rigidity lost, link breaks "
      f"| {r['final']['formation_error_mean']:.1e} m, {r['min_log10_det_bff']:.2f}, {lost}x, {breaks} "
      f"| {anchor} | `orchestrator sim scenarios/paper-case-{c}.toml` |")
PY
done

# The in-process simulator, 1 kHz, exact projection: wall time per simulated second; in the
# plane, then in space (double integrators on three layers of a face-centred cubic lattice).
for dim in 2 3; do
  for n in $sizes; do
    "$bin" generate --agents "$n" --seed 1 --duration-s "$sim_s" --solver projection \
      --dimension "$dim" --out "$work/swarm-$dim-$n.toml" >/dev/null
    "$bin" sim "$work/swarm-$dim-$n.toml" --out "$work/sim-$dim-$n" --no-plots -q >/dev/null
    python3 - "$work/sim-$dim-$n/report.json" "$n" "$sim_s" "$dim" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); n, d, dim = sys.argv[2], float(sys.argv[3]), sys.argv[4]
w = r["wall_time_s"] / d
where, flag, beside = ("", "", "real time is 1.0") if dim == "2" else (
    " in space", " --dimension 3", "real time is 1.0; the planar row above")
print(f"| sim{where}, {n} agents at 1 kHz (projection) | {w:.3f} s per simulated s "
      f"| {beside} | `orchestrator generate --agents {n} --seed 1{flag}`, then `sim` |")
PY
  done
done

# Collision avoidance: the safety QP alone (criterion), then the simulator with [safety] on and
# off, back to back.
cargo bench -p benchmarks --bench controller --quiet -- safe_qp --warm-up-time 1 \
  --measurement-time 2 >/dev/null 2>&1
python3 - target/criterion/safe_qp <<'PY'
import json, os, sys
def ns(name):
    e = json.load(open(os.path.join(sys.argv[1], name, "new", "estimates.json")))
    return e["mean"]["point_estimate"]
def fmt(v):
    return f"{v:.0f} ns" if v < 1e3 else f"{v / 1e3:.1f} us"
for solver, label in [("exact", "exact active set"), ("clarabel", "Clarabel, updated in place")]:
    cells = ", ".join(f"{k}: {fmt(ns(f'{solver}_{k}'))}" for k in [0, 4, 8, 32])
    print(f"| safety QP, {label}, in the ball: 0, 4, 8, 32 neighbour half-spaces | {cells} "
          f"| goal under 1 us at 8 (exact) | `cargo bench -p benchmarks --bench controller -- safe_qp` |")
PY
for dim in 2 3; do
  n=1024
  "$bin" generate --agents "$n" --seed 1 --duration-s "$sim_s" --solver projection --safety \
    --dimension "$dim" --out "$work/safe-$dim-$n.toml" >/dev/null
  "$bin" sim "$work/safe-$dim-$n.toml" --out "$work/safe-$dim-$n" --no-plots -q >/dev/null
  "$bin" sim "$work/swarm-$dim-$n.toml" --out "$work/bare-$dim-$n" --no-plots -q >/dev/null
  python3 - "$work/safe-$dim-$n/report.json" "$work/bare-$dim-$n/report.json" "$sim_s" "$dim" <<'PY'
import json, sys
on, off = (json.load(open(f)) for f in sys.argv[1:3]); d, dim = float(sys.argv[3]), sys.argv[4]
where, flag = ("", "") if dim == "2" else (" in space", " --dimension 3")
s = on["safety"]
print(f"| sim{where}, 1024 agents at 1 kHz, collision avoidance on | {on['wall_time_s'] / d:.3f} s per simulated s; "
      f"closest pair {s['min_distance']:.2f} m, {s['brakes']} braking agent-ticks | off, same swarm, back to back: "
      f"{off['wall_time_s'] / d:.3f} s | `orchestrator generate --agents 1024 --seed 1 --safety{flag}`, then `sim` |")
PY
done

# Parameter sweeps: 20 runs of case (iii) (embedded, 30 s each) with one job, then with one per
# core, back to back; the sum of the runs' own sim times beside it (the sweep's overhead).
for jobs in 1 2; do
  start=$(date +%s.%N)
  "$bin" sweep --set sensing.eta=1.2:1.6:10 --set reach_cbf.gamma_deg=10,20 --jobs "$jobs" \
    --out "$work/sweep-$jobs" -q >/dev/null
  end=$(date +%s.%N)
  echo "$start $end" > "$work/sweep-$jobs/wall"
done
python3 - "$work/sweep-1" "$work/sweep-2" <<'PY'
import csv, sys
def read(d):
    rows = list(csv.DictReader(open(f"{d}/sweep.csv")))
    start, end = map(float, open(f"{d}/wall").read().split())
    return rows, end - start
(one, w1), (two, w2) = read(sys.argv[1]), read(sys.argv[2])
sims = sum(float(r["wall_time_s"]) for r in one)
print(f"| sweep of case (iii), 20 runs of 30 simulated s: 1 job, 2 jobs | {len(one) / w1:.1f} runs/s, "
      f"{len(two) / w2:.1f} runs/s ({w1 / w2:.2f}x) | the runs' own sim time, 1 job: {sims:.1f} s of {w1:.1f} s "
      f"| `orchestrator sweep --set sensing.eta=1.2:1.6:10 --set reach_cbf.gamma_deg=10,20 --jobs 2` |")
PY

# The Python package's simulate against `orchestrator sim` of the same scenario, alternating,
# median of 3 each (needs `pip install ./python`; the row is left out without it).
if python3 -c "import swarm_formation" 2>/dev/null; then
  "$bin" generate --agents 256 --seed 1 --duration-s 10 --out "$work/py-256.toml" >/dev/null
  python3 - "$work/py-256.toml" "$bin" "$work/py-sim" <<'PY'
import json, statistics, subprocess, sys, time
import swarm_formation as sf
path, cli, out = sys.argv[1:4]
py, sh, loop = [], [], []
for _ in range(3):
    t = time.perf_counter(); run = sf.simulate(path); py.append(time.perf_counter() - t)
    loop.append(py[-1] - run.report["wall_time_s"])
    t = time.perf_counter()
    subprocess.run([cli, "sim", path, "--no-plots", "-q", "--out", out], check=True)
    sh.append(time.perf_counter() - t)
m = statistics.median
print(f"| Python `simulate` against `orchestrator sim`, 256 agents, 10 simulated s | {m(py):.2f} s against "
      f"{m(sh):.2f} s ({100 * (m(py) / m(sh) - 1):+.1f} %); the binding's own {1000 * m(loop):.0f} ms "
      f"| goal under 5 % | `sf.simulate(path)` beside `orchestrator sim path --no-plots` |")
PY
fi

# The live view's cost on the tick: no view, a reading client, a stuck client (needs websockets).
if python3 -c "import websockets" 2>/dev/null; then
  python3 benches/live-view.py 3 2>/dev/null
fi

# Processes at 1 kHz, 8 agents (case iii), each QP variant, beside the floor of the same run.
"$bin" bench scenarios/paper-case-iii.toml --duration-s "$bench_s" --out "$work/bench" >/dev/null 2>&1
python3 - "$work/bench/bench.json" "$bench_s" <<'PY'
import json, sys
b = json.load(open(sys.argv[1]))
for r in b["rows"]:
    print(f"| processes, 8 agents at 1 kHz, {r['variant']}: tick p99, control loop p99 "
          f"| {r['tick_p99_us']:.0f} us, {r['loop_p99_us']:.0f} us; {r['deadline_misses']} misses "
          f"({r['runtime_misses']} the runtime's) of {r['ticks'] * r['agents']} agent-ticks, "
          f"{r['cpu_pct_of_one_core']:.0f} % of a core "
          f"| platform floor p99 {r['floor_p99_us']:.0f} us, max {r['floor_max_us']:.0f} us; deadline {b['deadline_us']:.0f} us "
          f"| `orchestrator bench scenarios/paper-case-iii.toml --duration-s {sys.argv[2]}` |")
PY

# The link's security on against off, back to back: 2 of 8 agents remote at 100 Hz over loopback.
for link in "tls/127.0.0.1:17471" "tcp/127.0.0.1:17472 --insecure-link"; do
  name=$(echo "$link" | cut -c1-3)
  # shellcheck disable=SC2086
  "$bin" bench scenarios/paper-case-iii.toml --variants projection --rate-hz 100 \
    --duration-s "$bench_s" --remote-counts 2 --link $link --out "$work/link-$name" >/dev/null 2>&1
  python3 - "$work/link-$name/bench.json" "$link" "$bench_s" <<'PY'
import json, sys
b = json.load(open(sys.argv[1])); r = b["rows"][-1]; z = r["remote"]; link = sys.argv[2]
what = "TLS, mutual certificates, sealed claims" if link.startswith("tls") else "plain TCP (--insecure-link)"
print(f"| remote agents, 2 of 8 at 100 Hz over loopback, {what}: Zenoh loop p50 / p99 "
      f"| {z['zenoh_loop_p50_us']:.0f} / {z['zenoh_loop_p99_us']:.0f} us; {z['link_misses']} link misses; "
      f"{r['cpu_pct_of_one_core']:.0f} % of a core; {z['link_kbytes_per_s']:.0f} kB/s "
      f"| local loop p50 {z['local_loop_p50_us']:.0f} us; floor p99 {r['floor_p99_us']:.0f} us; deadline {b['deadline_us']:.0f} us "
      f"| `orchestrator bench scenarios/paper-case-iii.toml --variants projection --rate-hz 100 --remote-counts 2 --link {link}` |")
PY
done

# Real time over processes by swarm size and rate.
echo
# shellcheck disable=SC2086
benches/scale-table.sh $scale
