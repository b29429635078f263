//! One DDPG update at HAC's sizes (batch 1024, hidden [64, 64, 64]) with Ant Four Rooms' level-0 shapes
//! (state 29, goal 5, action 8): time per update and per batched actor/critic pass, one thread.
//!
//! `cargo run --release -p hacesak-hac --example update_cost [REPS]`

use std::time::Instant;

use hacesak_hac::nets::{Ddpg, NetSpec};
use hacesak_hac::replay::Batch;

fn main() {
    let reps: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    let (sd, gd, ad, n) = (29, 5, 8, 1024);
    let spec = NetSpec {
        state: sd,
        goal: gd,
        action: ad,
        action_low: vec![-1.0; ad],
        action_high: vec![1.0; ad],
        hidden: vec![64, 64, 64],
        q_bound: 27.0,
        gamma: 0.98,
        lr_actor: 1e-3,
        lr_critic: 1e-3,
        action_l2: 0.0,
    };
    let mut d = Ddpg::new(spec, &mut hacesak_env::make_rng(0, 0, 0));
    let fill =
        |rows: usize, w: usize| (0..rows * w).map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0).collect::<Vec<_>>();
    let b = Batch {
        s: fill(n, sd),
        a: fill(n, ad),
        r: vec![-1.0; n],
        s2: fill(n, sd),
        g: fill(n, gd),
        term: vec![0.0; n],
        len: n,
    };
    let time = |f: &mut dyn FnMut()| {
        for _ in 0..reps / 10 + 1 {
            f();
        }
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        t.elapsed().as_secs_f64() * 1e6 / reps as f64
    };
    let update = time(&mut || {
        d.update(&b).expect("update");
    });
    let x = fill(n, sd + gd);
    let mut out = Vec::new();
    let actor = time(&mut || d.act(&x, n, &mut out));
    let xq = fill(n, sd + gd + ad);
    let critic = time(&mut || {
        std::hint::black_box(d.q_values(&xq, n));
    });
    println!("DDPG update, batch {n}: {update:.0} µs; actor pass {actor:.0} µs; critic pass {critic:.0} µs");
}
