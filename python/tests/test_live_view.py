"""`orchestrator sim --live` seen by a real WebSocket client (the `websockets` library, not the
Foxglove SDK): the server's info, the channels it advertises with their schemas, decoded
messages; a client that stops reading does not hold the run up."""

import asyncio
import json
import socket
import struct
import subprocess
import time

import pytest

from test_swarm_formation import SCENARIOS, orchestrator

websockets = pytest.importorskip("websockets")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def connect(port: int):
    deadline = time.monotonic() + 20
    while True:
        try:
            return await websockets.connect(
                f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None
            )
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.05)


async def watch(port: int) -> dict:
    ws = await connect(port)
    stuck = await connect(port)  # subscribes to everything, then never reads
    info = json.loads(await ws.recv())
    channels = {}
    while len(channels) < 11:  # scene, rigidity, log and 8 agent states
        message = json.loads(await ws.recv())
        if message["op"] == "advertise":
            channels.update({c["topic"]: c for c in message["channels"]})
    wanted = ["/foxglove/scene", "/foxglove/rigidity", "/foxglove/agent/3/state"]
    await ws.send(json.dumps({
        "op": "subscribe",
        "subscriptions": [{"id": k, "channelId": channels[t]["id"]} for k, t in enumerate(wanted)],
    }))
    await stuck.send(json.dumps({
        "op": "subscribe",
        "subscriptions": [{"id": k, "channelId": c["id"]} for k, c in enumerate(channels.values())],
    }))
    got = {t: [] for t in wanted}
    while min(len(v) for v in got.values()) < 5:
        data = await asyncio.wait_for(ws.recv(), 20)
        if isinstance(data, bytes) and data[0] == 1:
            subscription, log_time = struct.unpack_from("<IQ", data, 1)
            got[wanted[subscription]].append((log_time, json.loads(data[13:])))
    await ws.close()
    return {"info": info, "channels": channels, "got": got}


def serve(tmp_path, command, duration, extra=()):
    """Runs `orchestrator <command>` of case (iii) cut to `duration` s with `--live` and watches
    it; what the client saw, after the run ended (successfully)."""
    scenario = tmp_path / "case-iii.toml"
    text = (SCENARIOS / "paper-case-iii.toml").read_text()
    scenario.write_text(text.replace("duration = 30.0", f"duration = {duration}"))
    port = free_port()
    run = subprocess.Popen(
        [orchestrator(), command, scenario, "--out", tmp_path / "out", "--no-plots", "-q",
         "--live", f"127.0.0.1:{port}", *extra],
        stdout=subprocess.DEVNULL,
    )
    try:
        seen = asyncio.run(watch(port))
        assert run.wait(timeout=60) == 0
    finally:
        run.kill()
    seen["port"] = port
    return seen


def test_a_live_simulation_serves_the_recordings_topics(tmp_path):
    seen = serve(tmp_path, "sim", 8.0, ["--pace", "2"])
    assert "paper-case-iii" in seen["info"]["name"]
    scene = seen["channels"]["/foxglove/scene"]
    assert scene["encoding"] == "json" and scene["schemaName"] == "foxglove.SceneUpdate"
    assert scene["schemaEncoding"] == "jsonschema"
    assert "entities" in json.loads(scene["schema"])["properties"]
    assert seen["channels"]["/foxglove/agent/8/state"]["schemaName"] == "swarm.AgentState"
    scenes = seen["got"]["/foxglove/scene"]
    swarm = next(e for e in scenes[-1][1]["entities"] if e["id"] == "swarm")
    assert len(swarm["spheres"]) == 8
    times = [t for t, _ in scenes]
    assert times == sorted(times) and times[-1] > times[0]
    rigidity = seen["got"]["/foxglove/rigidity"][-1][1]
    assert isinstance(rigidity["log10_det_bff"], float)
    assert seen["got"]["/foxglove/agent/3/state"][-1][1]["id"] == 3
    # The run ended whole though one client stopped reading, and the port is closed.
    assert json.loads((tmp_path / "out/report.json").read_text())["completion"]["complete"]
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", seen["port"]), timeout=1).close()


def test_a_run_of_processes_is_served_live_from_physics(tmp_path):
    seen = serve(tmp_path, "run", 4.0)
    assert len(seen["got"]["/foxglove/scene"]) >= 5
    report = json.loads((tmp_path / "out/report.json").read_text())
    assert report["completion"]["complete"]
