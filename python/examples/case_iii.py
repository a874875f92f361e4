"""The paper's case (iii) from Python: simulate it and draw its figure (the trajectories, the
formation error and log10 det B_ff over time) with matplotlib.

    pip install "./python[plot]"
    python3 python/examples/case_iii.py            # writes case-iii.png
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import swarm_formation as sf  # noqa: E402


def main(out: str = "case-iii.png") -> None:
    scenario = sf.Scenario()  # the embedded case (iii); sf.Scenario("scenarios/...toml") for others
    run = sf.simulate(scenario)
    leaders = set(run.agent_ids) - set(run.follower_ids)
    fig, (paths, error, det) = plt.subplots(1, 3, figsize=(16, 5))
    for a, agent in enumerate(run.agent_ids):
        xy = run.positions[:, a, :]
        style = dict(lw=2.5) if agent in leaders else dict(lw=1.0)
        paths.plot(xy[:, 0], xy[:, 1], label=f"agent {agent}", **style)
        paths.plot(*xy[-1], "o", color=paths.lines[-1].get_color())
    paths.set(title="trajectories", xlabel="x (m)", ylabel="y (m)", aspect="equal")
    paths.legend(fontsize=7)
    error.plot(run.t, run.formation_error)
    error.set(title="mean formation error", xlabel="t (s)", ylabel="m")
    det.plot(run.t, run.log10_det)
    det.set(title="log10 |det B_ff| (rigidity)", xlabel="t (s)")
    lost = run.report["rigidity_lost_intervals"]
    fig.suptitle(
        f"{run.report['scenario']}: final formation error "
        f"{run.report['final']['formation_error_mean']:.1e} m, rigidity lost {len(lost)} times"
    )
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
