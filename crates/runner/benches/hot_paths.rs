//! Criterion benchmarks of the hot paths: one DDPG update, batched and single policy calls, replay push and
//! sample, and one coordinator step over 64 environments (learning excluded). `cargo bench -p hacesak-runner`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};

use hacesak_env::{BatchEnv, make_rng};
use hacesak_hac::replay::{Batch, Dims, ReplayBuffer};
use hacesak_hac::{Agent, IterHac, coord_spec};
use hacesak_runner::config::{Overrides, RunConfig};

fn cfg(env: &str) -> RunConfig {
    cfg_variant(env, "hac-2l")
}

fn cfg_variant(env: &str, variant: &str) -> RunConfig {
    let sets = vec![format!("env={env}"), format!("variant={variant}")];
    RunConfig::resolve(&Overrides { sets, ..Default::default() }).expect("config")
}

fn benches(c: &mut Criterion) {
    let cfg = cfg("point-four-rooms");
    let task = cfg.env.make().expect("task");
    let mut agent = Agent::new(&cfg.hac, task.spec(), 0);

    // Replay: push and sample a 1024 minibatch.
    let dims = Dims { state: 2, action: 2, goal: 2 };
    let mut buf = ReplayBuffer::new(dims, 200_000);
    let row = [0.5f32; 2];
    c.bench_function("replay_push", |b| b.iter(|| buf.push(&row, &row, -1.0, &row, &row, false)));
    let mut rng = make_rng(0, 0, 0);
    // Rows of their own, so that the benches below sample a full buffer of varied transitions even when a
    // filter skips `replay_push` (which alone would leave it empty: an update on an empty minibatch).
    for k in 0..20_000 {
        let x = [(k % 97) as f32 / 50.0 - 1.0, (k % 89) as f32 / 45.0 - 1.0];
        buf.push(&x, &[x[1], -x[0]], -1.0, &[x[0] + 0.01, x[1] - 0.01], &row, k % 10 == 0);
    }
    let mut batch = Batch::default();
    c.bench_function("replay_sample_1024", |b| b.iter(|| buf.sample(&mut rng, 1024, &mut batch)));

    // Networks: policy calls and one update.
    let nets = &mut agent.levels[0].nets;
    let w = nets.spec().state + nets.spec().goal;
    let x: Vec<f32> = (0..64 * w).map(|i| (i % 9) as f32 * 0.1).collect();
    let mut out = Vec::new();
    c.bench_function("policy_b1", |b| b.iter(|| nets.act(black_box(&x[..w]), 1, &mut out)));
    c.bench_function("policy_b64", |b| b.iter(|| nets.act(black_box(&x), 64, &mut out)));
    let mut batch = Batch::default();
    buf.sample(&mut rng, 1024, &mut batch);
    c.bench_function("ddpg_update_1024", |b| b.iter(|| nets.update(&batch).expect("update")));

    // The surprise explorer of level 0: one Lewis/Clark step (its default minibatch) and one proposal.
    let scfg = cfg_variant("point-four-rooms", "hac-e-sak");
    let sagent = Agent::new(&scfg.hac, task.spec(), 0);
    let mut sp = sagent.levels.into_iter().next().and_then(|l| l.surprise).expect("a surprise level");
    let mut small = Batch::default();
    buf.sample(&mut rng, scfg.hac.surprise.batch_size, &mut small);
    c.bench_function("surprise_step_256", |b| b.iter(|| sp.nets.train_step(&small).expect("step")));
    let sa: Vec<f32> = (0..4).map(|i| i as f32 * 0.1).collect();
    c.bench_function("lewis_propose_b1", |b| b.iter(|| sp.nets.propose(black_box(&sa), 1, &mut out)));

    // One coordinator step over 64 environments (acting, stepping, recording; no learning).
    let mut envs = BatchEnv::new(task.clone(), 64, 0, 1, 1).expect("batch");
    let mut coord = IterHac::new(coord_spec(&cfg.hac, task.spec(), true), &envs, 0, 0);
    let mut done = Vec::new();
    c.bench_function("coordinator_step_64_envs", |b| {
        b.iter(|| {
            done.clear();
            coord.step(&mut envs, &mut agent, &mut done);
        })
    });
}

criterion_group! {
    name = hot;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = benches
}
criterion_main!(hot);
