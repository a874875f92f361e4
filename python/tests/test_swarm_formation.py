"""swarm_formation against the CLI it shares its crates with: the same validation messages, the
same simulation bit for bit, the GIL released while it runs, a controller stepped by hand."""

import json
import os
import pathlib
import subprocess
import threading

import numpy as np
import pytest

import swarm_formation as sf

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def orchestrator() -> pathlib.Path:
    path = pathlib.Path(os.environ.get("SWARM_ORCHESTRATOR", ROOT / "target/release/orchestrator"))
    assert path.is_file(), f"{path} is missing: build it with `cargo build --release -p orchestrator`"
    return path


def test_a_scenario_loads_from_a_path_a_string_and_a_dict_alike():
    path = SCENARIOS / "paper-case-iii.toml"
    from_path = sf.Scenario(str(path))
    assert sf.Scenario.load(path).to_dict() == from_path.to_dict()
    assert sf.Scenario(path.read_text()).to_dict() == from_path.to_dict()
    assert sf.Scenario.from_dict(from_path.to_dict()).to_toml() == from_path.to_toml()
    assert from_path.name == "paper-case-iii"
    assert from_path.dimension == 2
    assert from_path.agent_ids == list(range(1, 9))
    assert sf.Scenario().name == "paper-case-iii"


def test_an_edit_is_checked_with_the_cli_rules_and_words(tmp_path):
    s = sf.Scenario(SCENARIOS / "paper-case-iii.toml")
    s.set("sensing.eta", 3)
    assert s.get("sensing.eta") == 3.0 and isinstance(s.get("sensing.eta"), float)
    with pytest.raises(sf.ScenarioError) as raised:
        s.validate()
    saved = tmp_path / "bad.toml"
    s.save(saved)
    cli = subprocess.run([orchestrator(), "validate", saved], capture_output=True, text=True)
    assert cli.returncode != 0
    cli_message = cli.stderr.strip().removeprefix("error: ")
    # The same violations, named the same way (the origin differs: a file against an object).
    python_lines = str(raised.value).splitlines()[1:]
    assert python_lines and python_lines == cli_message.splitlines()[1:]
    assert "sensing.eta" in str(raised.value)
    with pytest.raises(sf.ScenarioError, match="does not parse"):
        sf.Scenario.from_toml("name = [unclosed").validate()
    with pytest.raises(sf.ScenarioError, match="agents is a list of 8"):
        s.set("agents.12.id", 3)


def test_simulate_gives_the_numbers_of_orchestrator_sim_bit_for_bit(tmp_path):
    path = SCENARIOS / "paper-case-iii.toml"
    out = tmp_path / "sim"
    subprocess.run([orchestrator(), "sim", path, "--out", out, "--no-plots", "-q"], check=True)
    run = sf.simulate(str(path))
    series = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    ids = run.agent_ids
    assert run.positions.shape == (len(series), len(ids), 2)
    assert np.array_equal(run.t, series["t"])
    for a, i in enumerate(ids):
        assert np.array_equal(run.positions[:, a, 0], series[f"x_{i}"])
        assert np.array_equal(run.positions[:, a, 1], series[f"y_{i}"])
    for k, i in enumerate(run.follower_ids):
        assert np.array_equal(run.modes[:, k], series[f"mode_{i}"].astype(np.uint8))
    assert np.array_equal(run.log10_det, series["log10_det_bff"])
    assert np.array_equal(run.lambda_min, series["lambda_min_bff"])
    report = json.loads((out / "report.json").read_text())
    for r in (report, run.report):
        r.pop("wall_time_s")
    assert run.report == report
    # The velocities are the positions' rate (but where the disturbance adds its own velocity
    # to p'): the trapezoid of two rows is the step taken.
    dt = np.diff(run.t)[:, None, None]
    step = 0.5 * (run.velocities[1:] + run.velocities[:-1]) * dt
    moved = np.diff(run.positions, axis=0)
    close = np.abs(step - moved).max(axis=2) < 1e-6
    assert close.mean() > 0.9, close.mean()
    assert np.abs(run.velocities).max() > 0.1


def test_other_python_threads_run_while_it_simulates():
    scenario = sf.Scenario(SCENARIOS / "paper-case-iii.toml")
    scenario.set("simulation.duration", 60.0)
    done = threading.Event()
    result = {}

    def run():
        result["sim"] = sf.simulate(scenario)
        done.set()

    worker = threading.Thread(target=run)
    worker.start()
    spins = 0
    while not done.is_set():
        spins += 1
    worker.join()
    # Holding the GIL for the whole run would leave this loop at a handful of turns.
    assert spins > 10_000, spins
    assert result["sim"].t[-1] == pytest.approx(60.0)


def test_a_controller_steps_on_a_measurement_written_by_hand():
    scenario = sf.Scenario(SCENARIOS / "paper-case-iii.toml")
    measurement = {
        "time": 0.0,
        "own_velocity": [0.0, 0.0],
        "neighbours": [
            {"id": 1, "relative_position": [-1.0, 0.2], "relative_velocity": [0.1, 0.0]},
            {"id": 2, "relative_position": [-0.8, -0.9], "relative_velocity": [0.1, 0.0]},
        ],
    }
    first = sf.Controller(scenario, 3).step(measurement)
    again = sf.Controller(scenario, 3).step(measurement)
    assert first == again
    assert len(first["input"]) == 3 and all(np.isfinite(first["input"]))
    assert first["mode"] == "bearing"
    assert first["sequence"] == 1
    # Nothing sensed of its references: the follower cannot steer on them.
    alone = sf.Controller(scenario, 3).step({"time": 0.0, "own_velocity": [0.0, 0.0]})
    assert alone["input"] != first["input"]
    with pytest.raises(KeyError, match="no agent 99"):
        sf.Controller(scenario, 99)
    with pytest.raises(ValueError, match="own_velocity has 4 components"):
        sf.Controller(scenario, 3).step({"time": 0.0, "own_velocity": [0, 0, 0, 0]})


def test_the_example_draws_the_papers_case_iii(tmp_path):
    pytest.importorskip("matplotlib", reason='pip install "./python[plot]" for the example')
    out = tmp_path / "case-iii.png"
    subprocess.run(["python3", ROOT / "python/examples/case_iii.py", out], check=True)
    assert out.stat().st_size > 10_000


def test_a_sweep_from_python_has_the_cli_rows(tmp_path):
    fields = {"sensing.eta": [1.3, 1.45], "simulation.duration": "3..4"}
    rows = sf.sweep(None, fields, jobs=2)
    assert [r["run"] for r in rows] == [0, 1, 2, 3]
    assert all(r["status"] == "ok" for r in rows)
    out = tmp_path / "cli"
    subprocess.run(
        [orchestrator(), "sweep", "--set", "sensing.eta=1.3,1.45", "--set",
         "simulation.duration=3..4", "--out", out, "-q"],
        check=True,
    )
    import csv

    cli = list(csv.DictReader(open(out / "sweep.csv")))
    for mine, theirs in zip(rows, cli):
        for figure in ("final.formation_error_mean", "min_log10_det_bff", "qp.solves"):
            assert repr(mine[figure]) == theirs[figure] or str(mine[figure]) == theirs[figure]
    refused = sf.sweep(SCENARIOS / "paper-case-iii.toml", {"sensing.eta": [-1.0]})
    assert refused[0]["status"] == "failed" and "sensing.eta" in refused[0]["error"]
    with pytest.raises(sf.ScenarioError, match="unknown field `etta`"):
        sf.sweep(None, {"sensing.etta": [1.0]})


def test_a_sweep_on_a_dask_cluster_equals_the_local_one():
    distributed = pytest.importorskip("dask.distributed")
    fields = {"seed": range(1, 5), "generate.agents": [12], "simulation.duration": [2.0]}
    local = sf.sweep(None, fields, jobs=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            remote = sf.sweep(None, fields, client=client)
    for rows in (local, remote):
        for r in rows:
            r.pop("wall_time_s")
    assert remote == local
    assert len({r["final.formation_error_mean"] for r in local}) == 4


def test_a_recording_reads_into_the_arrays_of_the_same_run(tmp_path):
    path = SCENARIOS / "paper-case-iii.toml"
    subprocess.run(
        [orchestrator(), "sim", path, "--out", tmp_path, "--no-plots", "-q", "--record", "full"],
        check=True,
    )
    rec = sf.read_recording(tmp_path / "recording.mcap")
    run = sf.simulate(path)
    assert rec["agent_ids"] == run.agent_ids
    # The states are recorded at the time series' rows: the same positions and velocities, to
    # the bit.
    assert rec["positions"].shape == (len(run.t), 8, 3)
    assert np.array_equal(rec["state_t"], run.t)
    assert np.array_equal(rec["positions"][:, :, :2], run.positions)
    assert np.array_equal(rec["velocities"][:, :, :2], run.velocities)
    assert rec["command_accepted"].all() and len(rec["command_tick"]) == 8 * 30_000
    (tmp_path / "cut.mcap").write_bytes((tmp_path / "recording.mcap").read_bytes()[:5000])
    with pytest.raises(ValueError):
        sf.read_recording(tmp_path / "cut.mcap")
