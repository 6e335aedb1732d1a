//! In-process costs of producing and consuming one payload, without any
//! IPC: what part of a hop is the bytes rather than the transport.
//!
//! * `copy`: writing the payload once (what the iceoryx2 pinger does into
//!   its loan, and the echo from the received sample into its own).
//! * `encode` / `decode`: postcard into the frame buffer / back into owned
//!   messages (what each UDS peer does per message).

use crate::payload::{AlertFrame, Payload, PlanFrame, PlanFrameRef, SegW};
use crate::stats::percentile_sorted;
use fortune_interfaces::{SegmentMsg, now_ns};
use serde_json::{Value, json};
use std::hint::black_box;

pub struct Codec {
    pub payload: Payload,
    pub copy_us: f64,
    pub encode_us: f64,
    pub decode_us: f64,
}

impl Codec {
    pub fn json(&self) -> Value {
        json!({
            "payload": self.payload.name(),
            "copy_p50_us": self.copy_us,
            "encode_p50_us": self.encode_us,
            "decode_p50_us": self.decode_us,
        })
    }
}

fn p50_us(mut v: Vec<u64>) -> f64 {
    v.sort_unstable();
    percentile_sorted(&v, 50.0) as f64 / 1000.0
}

/// Median cost of each step over `iters` repetitions.
pub fn measure(payload: Payload, segments: &[SegmentMsg], iters: usize) -> Codec {
    let mut buf = vec![0u8; crate::uds::frame_capacity(segments.len())];
    let (mut copy, mut enc, mut dec) = (Vec::new(), Vec::new(), Vec::new());
    if payload == Payload::Alert {
        let a = crate::payload::alert_template();
        for i in 0..iters {
            let t0 = now_ns();
            let dst = black_box(a);
            let t1 = now_ns();
            let len = postcard::to_slice(&AlertFrame(a), &mut buf).unwrap().len();
            let t2 = now_ns();
            let back: AlertFrame = postcard::from_bytes(&buf[..len]).unwrap();
            let t3 = now_ns();
            black_box((&back, &dst, i));
            copy.push(t1 - t0);
            enc.push(t2 - t1);
            dec.push(t3 - t2);
        }
    } else {
        let segs: Vec<SegW> = segments.iter().map(|s| SegW(*s)).collect();
        let mut dst = vec![SegmentMsg::default(); segments.len()];
        let h = crate::payload::plan_header(1, payload.uavs(), segments.len());
        for _ in 0..iters {
            let t0 = now_ns();
            dst.copy_from_slice(black_box(segments));
            black_box(&dst);
            let t1 = now_ns();
            let len = postcard::to_slice(
                &PlanFrameRef {
                    header: h,
                    segments: &segs,
                },
                &mut buf,
            )
            .unwrap()
            .len();
            let t2 = now_ns();
            let back: PlanFrame = postcard::from_bytes(&buf[..len]).unwrap();
            black_box(&back);
            drop(back);
            let t3 = now_ns();
            copy.push(t1 - t0);
            enc.push(t2 - t1);
            dec.push(t3 - t2);
        }
    }
    Codec {
        payload,
        copy_us: p50_us(copy),
        encode_us: p50_us(enc),
        decode_us: p50_us(dec),
    }
}
