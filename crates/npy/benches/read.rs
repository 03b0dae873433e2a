//! This crate's `.npy`/`.npz` reader against `npyz` on the same bytes: the arrays hoipage reads
//! most (a person's per-frame vertices, lifted point sets, an object's labels) and a
//! compressed archive. The module comment of `src/lib.rs` records the figures.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::io::Cursor;

/// (49, 10475, 3) float32: one person's vertices in every frame of a clip.
fn vertices() -> Vec<f32> {
    (0..49 * 10_475 * 3)
        .map(|i| (i % 977) as f32 * 1e-3)
        .collect()
}

fn npy_reading(c: &mut Criterion) {
    let v = vertices();
    let bytes = npy::encode_npy(&[49, 10_475, 3], &v);
    let labels: Vec<i64> = (0..200_000).map(|i| i % 7 - 1).collect();
    let label_bytes = npy::encode_npy(&[labels.len()], &labels);

    let mut g = c.benchmark_group("npy_f32_vertices_49x10475x3");
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.bench_function("hoipage", |b| {
        b.iter(|| black_box(npy::parse_npy(&bytes).expect("valid").to_f32()))
    });
    g.bench_function("hoipage_as_f64", |b| {
        b.iter(|| black_box(npy::parse_npy(&bytes).expect("valid").to_f64()))
    });
    g.bench_function("npyz", |b| {
        b.iter(|| {
            let f = npyz::NpyFile::new(&bytes[..]).expect("valid");
            black_box(f.into_vec::<f32>().expect("f32"))
        })
    });
    g.finish();

    let mut g = c.benchmark_group("npy_i64_labels_200k");
    g.throughput(Throughput::Bytes(label_bytes.len() as u64));
    g.bench_function("hoipage", |b| {
        b.iter(|| black_box(npy::parse_npy(&label_bytes).expect("valid").to_i64()))
    });
    g.bench_function("npyz", |b| {
        b.iter(|| {
            let f = npyz::NpyFile::new(&label_bytes[..]).expect("valid");
            black_box(f.into_vec::<i64>().expect("i64"))
        })
    });
    g.finish();

    // A lifted observation file: points, offsets, pixels, labels, deflate-compressed.
    let points: Vec<f64> = (0..49 * 2000 * 3)
        .map(|i| (i % 1013) as f64 * 1e-3)
        .collect();
    let offsets: Vec<i64> = (0..=49).map(|f| f * 2000).collect();
    let pixels: Vec<f64> = (0..49 * 2000 * 2).map(|i| (i % 640) as f64).collect();
    let part: Vec<i64> = (0..49 * 2000).map(|i| i % 3 - 1).collect();
    let mut w = npy::NpzWriter::new();
    w.add("points", &[49 * 2000, 3], &points)
        .add("points_offsets", &[50], &offsets)
        .add("pixels", &[49 * 2000, 2], &pixels)
        .add("pixels_offsets", &[50], &offsets)
        .add("points_part", &[49 * 2000], &part);
    let npz = w.finish();
    let mut g = c.benchmark_group("npz_lifted_object_49x2000");
    g.throughput(Throughput::Bytes(npz.len() as u64));
    let path = std::path::Path::new("lifted.npz");
    g.bench_function("hoipage", |b| {
        b.iter(|| {
            let z = npy::Npz::from_bytes(path, &npz).expect("valid");
            black_box(z.f64("points", &[None, Some(3)]).expect("points").1.len())
        })
    });
    g.bench_function("npyz", |b| {
        b.iter(|| {
            let mut z = npyz::npz::NpzArchive::new(Cursor::new(&npz[..])).expect("valid");
            let mut n = 0;
            for name in ["points", "points_offsets", "pixels", "pixels_offsets"] {
                let a = z.by_name(name).expect("readable").expect("present");
                n += match name {
                    "points" | "pixels" => a.into_vec::<f64>().expect("f64").len(),
                    _ => a.into_vec::<i64>().expect("i64").len(),
                };
            }
            let a = z
                .by_name("points_part")
                .expect("readable")
                .expect("present");
            black_box(n + a.into_vec::<i64>().expect("i64").len())
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = npy_reading
}
criterion_main!(benches);
