//! TensorBoard event files: a run's metrics as scalars, readable by TensorBoard (`tensorboard --logdir runs/`).
//!
//! Each run folder gets `tb/events.out.tfevents.hacesak`, rewritten (atomically) from all of the run's
//! [`MetricsRow`]s whenever `metrics.csv` is, so that after a resume it holds each evaluation once. The step of
//! every scalar is the number of training episodes. Names (fixed):
//!
//! | tag | value |
//! |---|---|
//! | `eval/success_hac`, `eval/success_final_l2`, `eval/success_task` | greedy success rates |
//! | `eval/mean_return`, `eval/mean_steps`, `eval/task_return`, `eval/task_measure` | greedy return, length, the task's own return and measure (`task_measure` only where finite) |
//! | `train/success` | success of the training episodes since the previous evaluation |
//! | `train/env_steps`, `train/wall_s` | training environment steps and seconds so far |
//! | `level{i}/{column}` | level `i`'s columns of `metrics.csv` (`critic_loss`, `actor_loss`, `mean_q`, `buffer`, `mode_test`, `mode_explore`, `mode_free`, `perturbation`, `clark_loss`, `clark_held_out`, `lewis_objective`, and revision 3's `gauss_disagreement`, `disagreement_ratio`, `surprise_explorer`, `surprise_other`, `lewis_entropy`; non-finite values are left out) |
//!
//! The format: a sequence of records `length (u64 LE), masked CRC-32C of length, data, masked CRC-32C of data`,
//! each data an `Event` protocol buffer (`wall_time`, `step`, and a `Summary` of `simple_value`s); the first
//! event names the file version `brain.Event:2`.

use crate::metrics::MetricsRow;

/// The event file's name inside a run's `tb/` folder.
pub const FILE_NAME: &str = "events.out.tfevents.hacesak";

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn bytes_field(out: &mut Vec<u8>, field: u32, data: &[u8]) {
    varint(out, u64::from(field << 3 | 2));
    varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

fn event(wall_time: f64, step: i64, payload: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut e = Vec::with_capacity(64);
    e.push(0x09); // field 1, 64-bit: wall_time
    e.extend_from_slice(&wall_time.to_le_bytes());
    e.push(0x10); // field 2, varint: step
    varint(&mut e, step as u64);
    payload(&mut e);
    e
}

fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c::crc32c(data);
    (c.rotate_right(15)).wrapping_add(0xa282_ead8)
}

fn record(out: &mut Vec<u8>, data: &[u8]) {
    let len = (data.len() as u64).to_le_bytes();
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
}

/// One event holding `scalars` (tag, value) at `step`.
fn scalars(wall_time: f64, step: i64, scalars: &[(String, f32)]) -> Vec<u8> {
    event(wall_time, step, |e| {
        let mut summary = Vec::new();
        for (tag, v) in scalars {
            let mut value = Vec::new();
            bytes_field(&mut value, 1, tag.as_bytes());
            value.push(0x15); // field 2, 32-bit: simple_value
            value.extend_from_slice(&v.to_le_bytes());
            bytes_field(&mut summary, 1, &value);
        }
        bytes_field(e, 5, &summary);
    })
}

/// The whole event file for `rows`; `start` is the Unix time at which the run's clock (`wall_s`) was 0.
pub fn event_file(rows: &[MetricsRow], start: f64) -> Vec<u8> {
    let mut out = Vec::new();
    record(&mut out, &event(start, 0, |e| bytes_field(e, 3, b"brain.Event:2")));
    for r in rows {
        record(&mut out, &scalars(start + r.wall_s, r.train_episodes as i64, &r.scalars()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::{EvalResult, LevelRow};

    /// A minimal reader: records (checking both CRCs), then each event's step and its (tag, value) pairs.
    fn read(bytes: &[u8]) -> Vec<(i64, Vec<(String, f32)>)> {
        fn varint(b: &[u8], i: &mut usize) -> u64 {
            let (mut v, mut shift) = (0u64, 0);
            loop {
                let x = b[*i];
                *i += 1;
                v |= u64::from(x & 0x7f) << shift;
                if x < 0x80 {
                    return v;
                }
                shift += 7;
            }
        }
        let mut out = Vec::new();
        let mut p = 0;
        while p < bytes.len() {
            let len = u64::from_le_bytes(bytes[p..p + 8].try_into().unwrap()) as usize;
            assert_eq!(masked_crc(&bytes[p..p + 8]), u32::from_le_bytes(bytes[p + 8..p + 12].try_into().unwrap()));
            let data = &bytes[p + 12..p + 12 + len];
            assert_eq!(masked_crc(data), u32::from_le_bytes(bytes[p + 12 + len..p + 16 + len].try_into().unwrap()));
            p += 16 + len;
            let (mut i, mut step, mut vals) = (0, 0i64, Vec::new());
            while i < data.len() {
                let key = varint(data, &mut i);
                match (key >> 3, key & 7) {
                    (1, 1) => i += 8,
                    (2, 0) => step = varint(data, &mut i) as i64,
                    (3, 2) => i += varint(data, &mut i) as usize,
                    (5, 2) => {
                        let end = varint(data, &mut i) as usize + i;
                        while i < end {
                            assert_eq!(varint(data, &mut i), 0x0a);
                            let vend = varint(data, &mut i) as usize + i;
                            assert_eq!(varint(data, &mut i), 0x0a);
                            let tl = varint(data, &mut i) as usize;
                            let tag = String::from_utf8(data[i..i + tl].to_vec()).unwrap();
                            i += tl;
                            assert_eq!(data[i], 0x15);
                            let v = f32::from_le_bytes(data[i + 1..i + 5].try_into().unwrap());
                            i += 5;
                            assert_eq!(i, vend);
                            vals.push((tag, v));
                        }
                    }
                    k => panic!("unexpected field {k:?}"),
                }
            }
            out.push((step, vals));
        }
        out
    }

    #[test]
    fn events_read_back_with_their_names_steps_and_values() {
        let row = |ep: usize, s: f64| MetricsRow {
            train_episodes: ep,
            env_steps: 10 * ep as u64,
            wall_s: ep as f64,
            eval: EvalResult { success_hac: s, task_measure: f64::NAN, ..Default::default() },
            train_success: 0.25,
            levels: vec![LevelRow { critic_loss: 0.5, buffer: 300, ..Default::default() }; 2],
        };
        let bytes = event_file(&[row(0, 0.0), row(200, 0.75)], 1.7e9);
        let ev = read(&bytes);
        assert_eq!(ev.len(), 3, "the version event and one per row");
        assert!(ev[0].1.is_empty());
        let (step, vals) = &ev[2];
        assert_eq!(*step, 200);
        let get = |t: &str| vals.iter().find(|(k, _)| k == t).map(|(_, v)| *v);
        assert_eq!(get("eval/success_hac"), Some(0.75));
        assert_eq!(get("train/env_steps"), Some(2000.0));
        assert_eq!(get("level1/buffer"), Some(300.0));
        assert_eq!(get("level0/critic_loss"), Some(0.5));
        assert_eq!(get("eval/task_measure"), None, "NaN values are left out");
    }

    #[test]
    fn crc32c_masking_matches_tensorflow() {
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283, "CRC-32C check value");
        // TensorFlow's mask: rotate right by 15, add 0xa282ead8.
        assert_eq!(masked_crc(b""), 0xa282_ead8);
        assert_eq!(masked_crc(b"123456789"), 0xc78a_b0e5);
    }
}
