//! In-process simulator throughput, in agent-steps per second (sensing, every controller,
//! recording and integration), for 8 agents (the paper's case iii) and 64-agent lattices.

use benchmarks::lattice;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use orchestrator::sim::simulate;
use swarm_model::{Scenario, DEFAULT_SCENARIO};

fn throughput(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulator");
    group.sample_size(10);
    let mut case_iii = Scenario::from_toml(DEFAULT_SCENARIO, "bench").unwrap();
    case_iii.simulation.duration = 5.0;
    let cases = [
        ("8-agents-case-iii-clarabel", case_iii),
        ("64-agents-lattice-clarabel", lattice(64, 1.0, "clarabel")),
        (
            "64-agents-lattice-projection",
            lattice(64, 1.0, "projection"),
        ),
    ];
    for (name, scenario) in cases {
        group.throughput(Throughput::Elements(
            scenario.agents.len() as u64 * scenario.steps(),
        ));
        group.bench_function(name, |b| b.iter(|| simulate(&scenario, |_| {}).unwrap()));
    }
    group.finish();
}

criterion_group!(benches, throughput);
criterion_main!(benches);
