//! Agent hot paths (`cargo bench --bench agent`): decision latency and batched greedy
//! inference of the critic, replay insert/sample/update, and one learner step.
//! torch runs on one thread and allocates through mimalloc, as in the binary.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::time::Duration;
use uavroute::agent::critic::Critic;
use uavroute::agent::learner::Learner;
use uavroute::agent::replay::{Batch, Replay};
use uavroute::agent::stacked::StackedLearner;
use uavroute::config::Config;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn quick<'a>(
    c: &'a mut Criterion,
    name: &str,
) -> criterion::BenchmarkGroup<'a, criterion::measurement::WallTime> {
    let mut g = c.benchmark_group(name);
    g.measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    g
}

/// The paper's critic (Table IV) and the default config's.
const NETS: [(&str, &[usize]); 2] = [
    ("paper_20x40x40x40", &[20, 40, 40, 40]),
    ("default_64x64", &[64, 64]),
];

fn inference(c: &mut Criterion) {
    uavroute::runtime::configure_torch(1);
    let mut g = quick(c, "critic_greedy");
    for (net, hidden) in NETS {
        let critic = Critic::new(3, hidden, 5, false, tch::Device::Cpu);
        for b in [1usize, 64, 1024, 16384] {
            let obs: Vec<f32> = (0..b * 3).map(|i| (i as f32 * 0.013).sin()).collect();
            let mut actions = vec![0usize; b];
            g.throughput(Throughput::Elements(b as u64));
            g.bench_with_input(BenchmarkId::new(net, b), &b, |bench, &b| {
                bench.iter(|| critic.greedy(&obs, b, &mut actions))
            });
        }
    }
    g.finish();
}

fn full_replay(capacity: usize) -> Replay {
    let mut cfg = Config::default().replay;
    cfg.capacity = capacity;
    let mut r = Replay::new(&cfg, 3, 1);
    for i in 0..capacity {
        let o = [(i % 97) as f32, 0.5, 0.5];
        r.push(&o, i % 5, 0.1, &o, 0.99);
    }
    r
}

fn replay(c: &mut Criterion) {
    let mut g = quick(c, "replay");
    for cap in [10_000usize, 1_000_000] {
        let mut r = full_replay(cap);
        let o = [0.1f32, 0.2, 0.3];
        g.bench_with_input(BenchmarkId::new("insert", cap), &cap, |b, _| {
            b.iter(|| r.push(&o, 1, 0.5, &o, 0.99))
        });
        let mut batch = Batch::default();
        g.bench_with_input(BenchmarkId::new("sample_k64", cap), &cap, |b, _| {
            b.iter(|| r.sample(64, &mut batch))
        });
        r.sample(64, &mut batch);
        let td: Vec<f32> = (0..64).map(|i| i as f32 * 0.01).collect();
        let idx = batch.index.clone();
        g.bench_with_input(BenchmarkId::new("update_k64", cap), &cap, |b, _| {
            b.iter(|| r.update_priorities(&idx, &td).unwrap())
        });
    }
    g.finish();
}

fn learner(c: &mut Criterion) {
    let mut g = quick(c, "learner_step");
    for (net, hidden) in NETS {
        for k in [64usize, 256] {
            let mut cfg = Config::default();
            cfg.agent.batch_size = k;
            cfg.agent.hidden = hidden.to_vec();
            let mut l = Learner::new(&cfg, 5).unwrap();
            let mut r = full_replay(10_000);
            let mut batch = Batch::default();
            let mut td = vec![];
            g.bench_with_input(BenchmarkId::new(net, k), &k, |b, &k| {
                b.iter(|| {
                    r.sample(k, &mut batch);
                    l.learn(&batch, &mut td).unwrap();
                    r.update_priorities(&batch.index, &td).unwrap();
                })
            });
        }
    }
    g.finish();
}

/// The floor of `train --seeds`: S stacked learners' gradient step on S batches, with
/// each seed's replay sample and priority update (no environment, no logging), per
/// call; divided by S it is the least a seed-step can cost here.
fn stacked(c: &mut Criterion) {
    let mut g = quick(c, "stacked_step");
    let cfg = Config::default();
    for s in [1usize, 4, 16, 64] {
        let states: Vec<_> = (0..s)
            .map(|k| {
                let mut c = cfg.clone();
                c.seed = k as u64 + 1;
                Learner::new(&c, 5).unwrap().state()
            })
            .collect();
        let mut l = StackedLearner::from_states(&cfg, 5, &states).unwrap();
        let mut replays: Vec<_> = (0..s).map(|_| full_replay(10_000)).collect();
        let mut batches = vec![Batch::default(); s];
        let mut td = vec![vec![]; s];
        g.throughput(Throughput::Elements(s as u64));
        g.bench_with_input(BenchmarkId::from_parameter(s), &s, |b, _| {
            b.iter(|| {
                for (r, batch) in replays.iter_mut().zip(&mut batches) {
                    r.sample(64, batch);
                }
                l.learn(&batches, &mut td).unwrap();
                for ((r, batch), td) in replays.iter_mut().zip(&batches).zip(&td) {
                    r.update_priorities(&batch.index, td).unwrap();
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, inference, replay, learner, stacked);
criterion_main!(benches);
