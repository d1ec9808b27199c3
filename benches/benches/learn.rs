//! Cost of the post-catch learning run time on the default model: one tick evaluates the KMP
//! (desired position and velocity) and the HVS (GMR over the stiffness encoding, decoded and
//! limited). Target: ≤ 2 µs per tick. Criterion reports the mean; a plain loop afterwards
//! times single calls and prints the median and the worst case.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use softcatch_benches::Summary;
use softcatch_core::learn::CatchingPoint;
use softcatch_host::learn::model::{ModelFile, PostCatchModel};

fn model() -> PostCatchModel {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/models/post_catch.json");
    match ModelFile::load(&path) {
        Ok((_, m)) => m,
        Err(e) => panic!("{e}"),
    }
}

const CATCH: CatchingPoint = CatchingPoint {
    position: Vector3::new(0.45, 0.0, 0.5),
    velocity: Vector3::new(0.0, 0.0, -0.9),
};

fn tick(m: &PostCatchModel, s: f64) -> f64 {
    let desired = m.kmp.evaluate(s).map(|o| o.position.z + o.velocity.z);
    let d = 0.9 * s.min(0.15);
    let k = m.stiffness.evaluate(d).map(|o| o.stiffness[(2, 2)]);
    desired.unwrap_or(0.0) + k.unwrap_or(0.0)
}

fn benches(c: &mut Criterion) {
    let mut m = model();
    let _ = m.kmp.adapt(&CATCH);
    let mut s = 0.0;
    let mut next = || {
        s = if s >= 0.6 { 0.0 } else { s + 1e-3 };
        s
    };
    c.bench_function("post-catch tick (KMP + HVS)", |b| {
        b.iter(|| tick(black_box(&m), black_box(next())))
    });
    c.bench_function("Kmp::evaluate", |b| {
        b.iter(|| m.kmp.evaluate(black_box(next())))
    });
    c.bench_function("HumanVariableStiffness::evaluate", |b| {
        b.iter(|| m.stiffness.evaluate(black_box(0.2 * next())))
    });
    c.bench_function("trajectory Gmr::evaluate", |b| {
        b.iter(|| m.trajectory.evaluate(black_box(next())))
    });
    let mut m2 = model();
    c.bench_function("Kmp::adapt (at impact)", |b| {
        b.iter(|| m2.kmp.adapt(black_box(&CATCH)))
    });

    // Single-call timings over one simulated post-catch phase, repeated.
    let mut samples = Vec::with_capacity(60_000);
    for _ in 0..100 {
        for i in 0..600 {
            let s = f64::from(i) * 1e-3;
            let t = Instant::now();
            black_box(tick(black_box(&m), black_box(s)));
            samples.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    if let Some(x) = Summary::of(&samples) {
        println!(
            "post-catch tick, single calls (µs, includes ~0.02 µs of timer): median {:.3}, \
             p99 {:.3}, p99.9 {:.3}, worst {:.3} over {} calls",
            x.median, x.p99, x.p999, x.max, x.count
        );
    }
}

criterion_group!(learn, benches);
criterion_main!(learn);
