//! Physics's own share of one tick, per swarm size: the sensing graph of the tick (candidates
//! filtered, neighbours listed), the world's step (integration, then that graph) and every
//! agent's measurement sensed. Generated swarms at rest in their formation, so the graph's grid
//! is searched once and each tick is the steady state: the candidates tested, nothing searched.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::time::Duration;
use swarm_model::geometry::Vec3;
use swarm_model::messages::Measurement;
use swarm_model::sensing::SensingGraph;
use swarm_model::SensingRange;
use swarm_world::World;

fn tick(c: &mut Criterion) {
    let mut group = c.benchmark_group("tick");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(3));
    for agents in [8usize, 1024, 10_000] {
        let scenario = benchmarks::generated(agents);
        group.throughput(Throughput::Elements(agents as u64));
        let positions: Vec<Vec3> = scenario.agents.iter().map(|a| a.initial_position).collect();
        let range = SensingRange::new(scenario.sensing.lambda);
        let mut graph = SensingGraph::with_capacity(range, agents, scenario.dimension);
        graph.rebuild(&positions);
        group.bench_function(BenchmarkId::new("sensing_graph", agents), |b| {
            b.iter(|| graph.rebuild(&positions))
        });
        let mut world = World::new(&scenario);
        let inputs = vec![Vec3::zeros(); agents];
        group.bench_function(BenchmarkId::new("world_step", agents), |b| {
            b.iter(|| world.step(&inputs))
        });
        let mut measurements = vec![Measurement::default(); agents];
        group.bench_function(BenchmarkId::new("sense_all", agents), |b| {
            b.iter(|| {
                for (a, m) in measurements.iter_mut().enumerate() {
                    world.sense(a, m);
                }
            })
        });
    }
    group.finish();
}

criterion_group!(benches, tick);
criterion_main!(benches);
