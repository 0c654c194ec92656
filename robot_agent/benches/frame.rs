//! Per-frame cost on the real NAO frame `../shared/data/htwk/image.yuv422`:
//! (a) histogram extraction of all visible tiles at stride 1, (b) the whole
//! per-frame step, (c) a plain pass summing every byte of the frame. After the
//! criterion groups it prints (a)'s throughput per byte read relative to (c)'s,
//! and (a)'s time with the dithered thresholds against the paper's hard ones.
//!
//! Run: `cargo bench -p robot_agent --bench frame`
#![allow(clippy::unwrap_used)]

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{criterion_group, Criterion};
use robot_agent::camera::{camera_pose, HeadAngles, Intrinsics, TorsoTilt};
use robot_agent::frames::{CameraToField, RobotPose};
use robot_agent::histogram::{HistogramExtractor, HistogramParams};
use robot_agent::yuyv::YuyvBuffer;
use robot_agent::{FrameInput, RoomAwareness, RoomAwarenessParams};

fn frame() -> Option<YuyvBuffer> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/htwk/image.yuv422");
    match robot_agent::image_files::load_yuyv_file(&path, 640, 480) {
        Ok(f) => Some(f),
        Err(e) => {
            eprintln!("skipped: {e} (the benchmark needs the real NAO frame beside the project)");
            None
        }
    }
}

/// A robot near its own penalty area looking across the hall, as in the frame.
fn pose() -> (RobotPose, HeadAngles) {
    (
        RobotPose::new(-3.0, -2.0, 0.6),
        HeadAngles {
            yaw: 0.0,
            pitch: 0.05,
        },
    )
}

fn byte_sum(data: &[u8]) -> u64 {
    data.iter().map(|&b| u64::from(b)).sum()
}

fn params(stride: u32) -> RoomAwarenessParams {
    RoomAwarenessParams {
        histogram: HistogramParams {
            stride,
            ..HistogramParams::default()
        },
        ..RoomAwarenessParams::default()
    }
}

fn step(ra: &mut RoomAwareness, img: &YuyvBuffer, k: u64) {
    let (pose, mut head) = pose();
    head.yaw = 0.02 * ((k % 40) as f64 - 20.0);
    let out = ra.update(&FrameInput::new(k as f64 / 30.0, img.view(), pose, head));
    black_box(out);
}

/// Camera, intrinsics and a stride-1 extractor for (a).
fn histogram_setup() -> (CameraToField, Intrinsics, HistogramExtractor) {
    let p1 = params(1);
    let (pose, head) = pose();
    let cam = camera_pose(&pose, head, TorsoTilt::default(), &p1.camera);
    (
        cam,
        Intrinsics::from_params(&p1.camera),
        HistogramExtractor::new(&p1.histogram, &p1.tiles),
    )
}

fn benches(c: &mut Criterion) {
    let Some(img) = frame() else { return };
    let (cam, intr, mut ex) = histogram_setup();

    c.bench_function("a_histograms_stride1", |b| {
        b.iter(|| black_box(ex.extract(&img.view(), &intr, &cam, &[]).len()))
    });
    c.bench_function("c_byte_sum", |b| {
        b.iter(|| black_box(byte_sum(black_box(&img.data))))
    });
    for stride in [1u32, 2] {
        let mut ra = RoomAwareness::new(&params(stride));
        let mut k = 0;
        c.bench_function(&format!("b_frame_step_stride{stride}"), |b| {
            b.iter(|| {
                k += 1;
                step(&mut ra, &img, k);
            })
        });
    }
}

/// Median time of one call over `repeats` batches of `n` calls.
fn median_time(mut f: impl FnMut(), n: u32, repeats: usize) -> Duration {
    for _ in 0..n {
        f();
    }
    let mut times: Vec<Duration> = (0..repeats)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..n {
                f();
            }
            t.elapsed() / n
        })
        .collect();
    times.sort();
    times[repeats / 2]
}

fn ratios() {
    let Some(img) = frame() else { return };
    let (cam, intr, mut ex) = histogram_setup();
    let pixels: u64 = ex
        .extract(&img.view(), &intr, &cam, &[])
        .iter()
        .map(|p| u64::from(p.pixels))
        .sum();
    let bytes_read = pixels * 2;
    let ta = median_time(
        || {
            black_box(ex.extract(&img.view(), &intr, &cam, &[]).len());
        },
        200,
        21,
    );
    let tc = median_time(
        || {
            black_box(byte_sum(black_box(&img.data)));
        },
        200,
        21,
    );
    let frame_bytes = img.data.len() as f64;
    let thr_a = bytes_read as f64 / ta.as_secs_f64();
    let thr_c = frame_bytes / tc.as_secs_f64();
    println!();
    println!("(a) histograms, stride 1: {:>8.1} us, {} tiles, {bytes_read} of {frame_bytes} bytes read, {:.0} MB/s", ta.as_secs_f64() * 1e6, ex.percepts().len(), thr_a / 1e6);
    println!(
        "(c) byte sum:              {:>8.1} us, {:.0} MB/s",
        tc.as_secs_f64() * 1e6,
        thr_c / 1e6
    );
    println!(
        "(a)/(c) throughput per byte read: {:.3} (target >= 0.25)",
        thr_a / thr_c
    );
    // (a) with the paper's hard thresholds, measured beside the dithered ones.
    let hard = HistogramParams {
        stride: 1,
        dither_y: 0.0,
        dither_chroma: 0.0,
        ..HistogramParams::default()
    };
    let mut ex_hard = HistogramExtractor::new(&hard, &params(1).tiles);
    let t_hard = median_time(
        || {
            black_box(ex_hard.extract(&img.view(), &intr, &cam, &[]).len());
        },
        200,
        21,
    );
    println!(
        "(a) with hard thresholds: {:>8.1} us; dithered/hard time: {:.3}",
        t_hard.as_secs_f64() * 1e6,
        ta.as_secs_f64() / t_hard.as_secs_f64()
    );
    for stride in [1u32, 2] {
        let mut ra = RoomAwareness::new(&params(stride));
        let mut k = 0;
        let tb = median_time(
            || {
                k += 1;
                step(&mut ra, &img, k);
            },
            200,
            21,
        );
        println!(
            "(b) whole per-frame step, stride {stride}: {:.1} us (target <= 1000 us)",
            tb.as_secs_f64() * 1e6
        );
    }
}

criterion_group! {
    name = group;
    config = Criterion::default().measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = benches
}

fn main() {
    group();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
