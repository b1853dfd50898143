//! Env-batch throughput: env steps per second for num_envs 1, 64, 1024, with the
//! closed-form arc, with RK4, and with roll dynamics (the F-16 fit; every decision
//! changes the command, the worst case) (`cargo bench --bench env_batch`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::time::Duration;
use uavroute::config::{Config, Integrator};
use uavroute::{EnvBatch, StepOut, Task};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("env_batch_step");
    g.measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    for (name, integrator, roll) in [
        ("closed_form", Integrator::Auto, false),
        ("rk4", Integrator::Rk4, false),
        ("roll", Integrator::Auto, true),
    ] {
        for n in [1usize, 64, 1024] {
            let mut cfg = Config::default();
            cfg.env.integrator = integrator;
            cfg.scenario.roll.enabled = roll;
            let mut batch = EnvBatch::with_streams(Task::from_config(&cfg), n, 1);
            let actions: Vec<Vec<usize>> = (0..16)
                .map(|k| (0..n).map(|i| (i * 7 + k) % 5).collect())
                .collect();
            let mut out = StepOut::default();
            let mut k = 0;
            g.throughput(Throughput::Elements(n as u64));
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| {
                    batch.step(&actions[k % 16], &mut out);
                    k += 1;
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
