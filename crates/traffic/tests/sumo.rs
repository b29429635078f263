//! The native ring against SUMO 1.15 through TraCI (`tests/sumo_ring.py`): the same ring (SUMO's circumference,
//! with its junction lanes), the same initial positions, every vehicle on Flow's IDM applied through
//! `slowDown` as Flow does.
//!
//! - Without noise, positions must agree within 0.5 m and speeds within 0.1 m/s over 1 000 steps, with the
//!   native `command_gain = 200/201` that reproduces `slowDown`'s partial step; the plain ballistic update
//!   (gain 1) is measured too and its difference reported.
//! - With noise (different random streams on the two sides), mean speed and speed spread over steps
//!   2 000–3 000 (once the stop-and-go wave has formed; at 1 000 steps it is still forming and the spread
//!   varies more between seeds than between simulators) must agree within 10 % averaged over 4 seeds.
//!
//! SUMO comes from Debian (`scripts/setup/setup-sumo.sh`, which the test runs). These tests are in the slow tier
//! (`#[ignore]`d in the default `cargo test`; `scripts/ci/test-slow.sh` and CI run them): where SUMO is missing
//! and cannot be installed they fail, never pass without having compared anything.

use std::path::{Path, PathBuf};
use std::process::Command;

use hacesak_traffic::ring::{RingParams, Rings};

const STEPS: usize = 1000;
const NOISY_STEPS: usize = 3000;
const N: usize = 22;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Installs SUMO if it is missing (`scripts/setup/setup-sumo.sh`, safe to run from several tests at once). Any
/// failure fails the test, also the script's status 77 (SUMO missing, and this user cannot install it: not
/// root, no sudo without a password): a comparison that did not run is not a pass.
fn ensure_sumo() {
    let status = Command::new("bash").arg(root().join("scripts/setup/setup-sumo.sh")).status();
    match status.map(|s| s.code()) {
        Ok(Some(0)) => {}
        Ok(Some(77)) => panic!(
            "SUMO is not installed and cannot be installed without root: as root, run scripts/setup/setup-sumo.sh (or \
             apt-get install sumo sumo-tools); this comparison with SUMO did not run"
        ),
        other => {
            panic!("scripts/setup/setup-sumo.sh failed ({other:?}): the SUMO comparison needs Debian's sumo package")
        }
    }
}

struct Sumo {
    circumference: f64,
    start: Vec<f64>,
    /// Per step: distance driven by each car, then its speed.
    rows: Vec<Vec<f64>>,
}

fn sumo(length: f64, noise: f64, seed: u64, steps: usize) -> Sumo {
    let dir = std::env::temp_dir().join(format!("hacesak-sumo-{}-{length}-{noise}-{seed}", std::process::id()));
    let out = Command::new("python3")
        .env("SUMO_HOME", "/usr/share/sumo")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/sumo_ring.py"))
        .arg(&dir)
        .args([length.to_string(), N.to_string(), "0.2".into(), steps.to_string(), noise.to_string(), seed.to_string()])
        .output()
        .unwrap();
    assert!(out.status.success(), "SUMO reference failed: {}", String::from_utf8_lossy(&out.stderr));
    let meta = std::fs::read_to_string(dir.join("meta.txt")).unwrap();
    let mut lines = meta.lines();
    let circumference: f64 = lines.next().unwrap().parse().unwrap();
    let start: Vec<f64> = lines.next().unwrap().split(' ').map(|x| x.parse().unwrap()).collect();
    let bytes = std::fs::read(dir.join("sumo.f64")).unwrap();
    let vals: Vec<f64> = bytes.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
    let rows = vals.chunks(2 * N).map(|c| c.to_vec()).collect();
    let _ = std::fs::remove_dir_all(&dir);
    Sumo { circumference, start, rows }
}

/// The native run from SUMO's start; rows like [`Sumo::rows`].
fn native(s: &Sumo, gain: f64, noise: f64, seed: u64) -> Vec<Vec<f64>> {
    let steps = s.rows.len() - 1;
    let p = RingParams { avs: 0, noise, warmup: 0, horizon: steps, command_gain: gain, ..RingParams::default() };
    let mut r = Rings::new(p, 1, seed, 0, 1).unwrap();
    r.set_state(0, s.circumference, &s.start, &[0.0; N]).unwrap();
    let row = |r: &Rings| {
        let mut v: Vec<f64> = r.positions(0).iter().zip(&s.start).map(|(x, x0)| x - x0).collect();
        v.extend_from_slice(r.speeds(0));
        v
    };
    let mut rows = vec![row(&r)];
    for _ in 0..steps {
        r.step(&[]);
        rows.push(row(&r));
    }
    rows
}

fn max_diff(a: &[Vec<f64>], b: &[Vec<f64>]) -> (f64, f64) {
    let (mut dx, mut dv) = (0.0f64, 0.0f64);
    for (ra, rb) in a.iter().zip(b) {
        for i in 0..N {
            dx = dx.max((ra[i] - rb[i]).abs());
            dv = dv.max((ra[N + i] - rb[N + i]).abs());
        }
    }
    (dx, dv)
}

#[test]
#[ignore = "slow tier: SUMO 1.15 (installed as root), one ring of 1 000 steps, 17 s measured"]
fn noiseless_ring_matches_sumo() {
    ensure_sumo();
    let s = sumo(230.0, 0.0, 0, STEPS);
    assert_eq!(s.rows.len(), STEPS + 1);
    assert!((s.circumference - 230.4).abs() < 1e-6, "SUMO's circumference {}", s.circumference);
    let (dx, dv) = max_diff(&native(&s, 200.0 / 201.0, 0.0, 0), &s.rows);
    let (dx1, dv1) = max_diff(&native(&s, 1.0, 0.0, 0), &s.rows);
    eprintln!(
        "native vs SUMO over {STEPS} steps: gain 200/201: {dx:.2e} m, {dv:.2e} m/s; plain ballistic: {dx1:.3} m, {dv1:.3} m/s"
    );
    assert!(dx < 0.5 && dv < 0.1, "positions differ by {dx} m, speeds by {dv} m/s");
    // The cars did move and a wave formed (a comparison of standing cars would say nothing).
    let last = s.rows.last().unwrap();
    assert!(last[..N].iter().all(|d| *d > 100.0), "cars barely moved");
}

fn stats(rows: &[Vec<f64>]) -> (f64, f64) {
    let tail = &rows[rows.len() - 1000..];
    let (mut mean, mut spread) = (0.0, 0.0);
    for r in tail {
        let v = &r[N..];
        let m = v.iter().sum::<f64>() / N as f64;
        mean += m;
        spread += (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / N as f64).sqrt();
    }
    (mean / tail.len() as f64, spread / tail.len() as f64)
}

#[test]
#[ignore = "slow tier: SUMO 1.15 (installed as root), 4 rings of 3 000 steps, 180 s measured under load"]
fn noisy_ring_statistics_match_sumo() {
    ensure_sumo();
    let (mut ms, mut ss, mut mn, mut sn) = (0.0, 0.0, 0.0, 0.0);
    let seeds = 4;
    for seed in 0..seeds {
        let s = sumo(230.0, 0.2, seed, NOISY_STEPS);
        let (m, sd) = stats(&s.rows);
        let (m2, sd2) = stats(&native(&s, 200.0 / 201.0, 0.2, seed));
        eprintln!("seed {seed}: SUMO mean {m:.3} spread {sd:.3}; native mean {m2:.3} spread {sd2:.3}");
        (ms, ss, mn, sn) = (ms + m, ss + sd, mn + m2, sn + sd2);
    }
    let (ms, ss, mn, sn) = (ms / seeds as f64, ss / seeds as f64, mn / seeds as f64, sn / seeds as f64);
    eprintln!("over {seeds} seeds: SUMO mean {ms:.3} spread {ss:.3}; native mean {mn:.3} spread {sn:.3}");
    assert!((mn - ms).abs() <= 0.1 * ms, "mean speed {mn} vs SUMO {ms}");
    assert!((sn - ss).abs() <= 0.1 * ss, "speed spread {sn} vs SUMO {ss}");
}

/// Per step of a highway run: (mean speed, speed std) in the control range.
fn sumo_highway(noise: f64, seed: u64, steps: usize) -> Vec<(f64, f64)> {
    let dir = std::env::temp_dir().join(format!("hacesak-sumo-hw-{}-{noise}-{seed}", std::process::id()));
    let out = Command::new("python3")
        .env("SUMO_HOME", "/usr/share/sumo")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/sumo_highway.py"))
        .arg(&dir)
        .args(["2215".into(), "6".into(), steps.to_string(), noise.to_string(), seed.to_string()])
        .output()
        .unwrap();
    assert!(out.status.success(), "SUMO reference failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(dir.join("stats.csv")).unwrap();
    let collisions: u64 = std::fs::read_to_string(dir.join("meta.txt")).unwrap().trim().parse().unwrap();
    assert_eq!(collisions, 0, "collisions in SUMO");
    let _ = std::fs::remove_dir_all(&dir);
    text.lines()
        .map(|l| {
            let mut f = l.split(',').map(|x| x.parse::<f64>().unwrap());
            (f.next().unwrap(), f.next().unwrap())
        })
        .collect()
}

fn native_highway(noise: f64, seed: u64, steps: usize) -> Vec<(f64, f64)> {
    use hacesak_traffic::highway::{HighwayParams, Highways};
    // Every step recorded from the empty road (no warm-up), AVs driving as humans, as the SUMO script does.
    let p = HighwayParams { noise, warmup: 0, horizon: steps, command_gain: 200.0 / 201.0, ..Default::default() };
    let mut h = Highways::new(p, 1, seed, 0, 1).unwrap();
    h.reset(0);
    (0..steps)
        .map(|_| {
            h.step_as_humans();
            let (m, sd, _) = h.control_stats(0);
            (m, sd)
        })
        .collect()
}

/// Mean speed and spread in the control range averaged over the second half of the run (steps 1 000–2 000:
/// the report's episode after its warm-up of 1 000, when the queue from the ghost edge fills the range).
fn highway_stats(rows: &[(f64, f64)]) -> (f64, f64) {
    let tail = &rows[rows.len() / 2..];
    let n = tail.len() as f64;
    (tail.iter().map(|r| r.0).sum::<f64>() / n, tail.iter().map(|r| r.1).sum::<f64>() / n)
}

#[test]
#[ignore = "slow tier: SUMO 1.15 (installed as root), 3 highways of 2 000 steps, 385 s measured under load"]
fn highway_statistics_match_sumo() {
    ensure_sumo();
    // Without noise: one run each.
    let (ms, ss) = highway_stats(&sumo_highway(0.0, 0, 2000));
    let (mn, sn) = highway_stats(&native_highway(0.0, 0, 2000));
    eprintln!(
        "highway, no noise, steps 1000-2000: SUMO mean {ms:.3} spread {ss:.3}; native mean {mn:.3} spread {sn:.3}"
    );
    assert!(ms > 3.0 && ss > 1.0, "SUMO shows no congestion: mean {ms}, spread {ss}");
    assert!((mn - ms).abs() <= 0.1 * ms, "mean speed {mn} vs SUMO {ms}");
    assert!((sn - ss).abs() <= 0.1 * ss, "speed spread {sn} vs SUMO {ss}");
    // With noise 0.3 (different random streams): averaged over 2 SUMO runs and 8 native runs.
    let (mut ms, mut ss) = (0.0, 0.0);
    for seed in 0..2 {
        let (m, s) = highway_stats(&sumo_highway(0.3, seed, 2000));
        eprintln!("SUMO seed {seed}: mean {m:.3} spread {s:.3}");
        (ms, ss) = (ms + m / 2.0, ss + s / 2.0);
    }
    let (mut mn, mut sn) = (0.0, 0.0);
    for seed in 0..8 {
        let (m, s) = highway_stats(&native_highway(0.3, seed, 2000));
        (mn, sn) = (mn + m / 8.0, sn + s / 8.0);
    }
    eprintln!(
        "highway, noise 0.3, steps 1000-2000: SUMO mean {ms:.3} spread {ss:.3}; native mean {mn:.3} spread {sn:.3}"
    );
    assert!((mn - ms).abs() <= 0.1 * ms, "mean speed {mn} vs SUMO {ms}");
    assert!((sn - ss).abs() <= 0.1 * ss, "speed spread {sn} vs SUMO {ss}");
}
