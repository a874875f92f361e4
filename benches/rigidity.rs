//! The rigidity monitor per evaluation, dense (LU of the dF x dF `B_ff`) against sparse (faer's
//! LDL^T, symbolic analysis reused, plus the inverse iteration for `lambda_min`), on generated
//! swarms in their desired formation, in the same run.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::time::Duration;
use swarm_model::geometry::follower_determinant;
use swarm_model::rigidity::RigidityMonitor;
use swarm_model::SensingRange;

fn monitor(c: &mut Criterion) {
    let mut group = c.benchmark_group("rigidity_per_evaluation");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(3));
    for agents in [64u32, 256, 1024, 4096] {
        let s = benchmarks::generated(agents as usize);
        let positions = s.desired_positions();
        let followers = s.follower_indices();
        let edges = SensingRange::new(s.sensing.lambda).edges(&positions);
        let mut sparse = RigidityMonitor::new(positions.len(), &followers, s.dimension);
        assert!(!sparse.evaluate(&positions, &edges).lost);
        group.bench_function(BenchmarkId::new("sparse", agents), |b| {
            b.iter(|| sparse.evaluate(&positions, &edges))
        });
        if agents <= 1024 {
            group.bench_function(BenchmarkId::new("dense", agents), |b| {
                b.iter(|| follower_determinant(&positions, &edges, &followers, s.dimension))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, monitor);
criterion_main!(benches);
