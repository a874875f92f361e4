#!/usr/bin/env python3
"""The live view's cost on physics's tick: `orchestrator run` of case (iii) (8 agents, 1 kHz,
10 s) with no live view, with `--live` and one client reading every topic, and with `--live` and
one client subscribed to every topic that never reads; back to back, `rounds` times. Prints one
line per run and a summary row for docs/BENCHMARKS.md. The client runs on the same 2 cores.

    benches/live-view.py [rounds]        # needs `pip install websockets` and a release build
"""

import asyncio
import json
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import websockets

ROOT = pathlib.Path(__file__).resolve().parents[1]
BIN = ROOT / "target/release/orchestrator"
PORT = 18800


async def connect():
    deadline = time.monotonic() + 20
    while True:
        try:
            return await websockets.connect(
                f"ws://127.0.0.1:{PORT}", subprotocols=["foxglove.sdk.v1"], max_size=None
            )
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.05)


async def client(reading: bool, done: asyncio.Event) -> int:
    ws = await connect()
    channels = {}
    while len(channels) < 11:
        message = json.loads(await ws.recv())
        if message["op"] == "advertise":
            channels.update({c["topic"]: c for c in message["channels"]})
    subscriptions = [{"id": k, "channelId": c["id"]} for k, c in enumerate(channels.values())]
    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
    received = 0
    while not done.is_set():
        if not reading:
            await asyncio.sleep(0.1)
            continue
        try:
            received += isinstance(await asyncio.wait_for(ws.recv(), 1), bytes)
        except (asyncio.TimeoutError, websockets.ConnectionClosed):
            break
    return received


async def run(scenario: pathlib.Path, mode: str, out: pathlib.Path):
    args = [BIN, "run", scenario, "--out", out, "-q"]
    if mode != "off":
        args += ["--live", f"127.0.0.1:{PORT}"]
    process = await asyncio.create_subprocess_exec(*args, stdout=subprocess.DEVNULL)
    done = asyncio.Event()
    watcher = asyncio.create_task(client(mode == "reading", done)) if mode != "off" else None
    await process.wait()
    done.set()
    received = await watcher if watcher else 0
    latency = json.loads((out / "latency.json").read_text())
    tick = latency["overall"]["tick_latency"]
    floor = latency["overall"]["platform_floor"]
    return {
        "mode": mode,
        "messages": received,
        "p50": tick["p50_ns"] / 1e3,
        "p99": tick["p99_ns"] / 1e3,
        "misses": latency["deadline_misses"],
        "runtime": latency["misses"]["runtime"],
        "floor_p99": floor["p99_ns"] / 1e3,
    }


def main(rounds: int = 3) -> None:
    work = pathlib.Path(tempfile.mkdtemp())
    scenario = work / "case-iii-10s.toml"
    text = (ROOT / "scenarios/paper-case-iii.toml").read_text()
    scenario.write_text(text.replace("duration = 30.0", "duration = 10.0", 1))
    rows = []
    for _ in range(rounds):
        for mode in ("off", "reading", "stuck"):
            r = asyncio.run(run(scenario, mode, work / mode))
            rows.append(r)
            print(f"{mode:8} tick p50 {r['p50']:4.0f} p99 {r['p99']:4.0f} us, {r['misses']} misses "
                  f"({r['runtime']} the runtime's), floor p99 {r['floor_p99']:.0f} us, "
                  f"{r['messages']} messages read", file=sys.stderr)
    def median(mode, key):
        return statistics.median(r[key] for r in rows if r["mode"] == mode)
    cells = "; ".join(
        f"{m}: p99 {median(m, 'p99'):.0f} us, {median(m, 'misses'):.0f} misses"
        for m in ("off", "reading", "stuck")
    )
    print(f"| live view, case (iii) at 1 kHz over processes, tick p99 and misses (median of {rounds}): "
          f"no view, a client reading, a client stuck | {cells} | floor p99 "
          f"{statistics.median(r['floor_p99'] for r in rows):.0f} us; a reading client gets "
          f"{median('reading', 'messages'):.0f} messages in 10 s | `benches/live-view.py` |")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
