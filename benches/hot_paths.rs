//! Criterion benches of the hot paths at a few batch sizes: the CPU reference, and
//! the GPU's count+scan and emit passes (each timed on the host around its own
//! submission, summed over chunks) and the whole call with readback.
//! `cargo bench --bench hot_paths`.

#![allow(missing_docs)] // criterion_group! generates an undocumented function

use std::time::Duration;

use casteljau::tessellate::gpu::{EmitMapping, GpuTessellator};
use casteljau::{Bezier, Segment, TessellationOptions, tessellate_cpu};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec3;

fn random_cubics(count: usize) -> Vec<Segment> {
    let mut state = 0x5eedu64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..count)
        .map(|_| {
            let (x, y) = (1024.0 * next(), 1024.0 * next());
            let pts = (0..4)
                .map(|_| DVec3::new(x + 32.0 * next() - 16.0, y + 32.0 * next() - 16.0, 0.0))
                .collect();
            Segment::Bezier(Bezier::new(pts).expect("finite"))
        })
        .collect()
}

fn hot_paths(c: &mut Criterion) {
    let options = TessellationOptions::new(0.25).expect("tolerance");
    let gpu = GpuTessellator::from_env().ok();
    for size in [1_000usize, 10_000, 100_000] {
        let segments = random_cubics(size);
        let mut group = c.benchmark_group("hot_paths");
        group.throughput(Throughput::Elements(size as u64));
        group.bench_with_input(
            BenchmarkId::new("cpu_reference", size),
            &segments,
            |b, s| b.iter(|| tessellate_cpu(s, &options).expect("cpu")),
        );
        if let Some(gpu) = &gpu {
            group.bench_with_input(
                BenchmarkId::new("gpu_count_scan", size),
                &segments,
                |b, s| {
                    b.iter_custom(|iters| {
                        (0..iters)
                            .map(|_| {
                                gpu.tessellate_resident_timed(s, &options)
                                    .expect("gpu")
                                    .1
                                    .count_scan
                            })
                            .sum::<Duration>()
                    })
                },
            );
            group.bench_with_input(BenchmarkId::new("gpu_emit", size), &segments, |b, s| {
                b.iter_custom(|iters| {
                    (0..iters)
                        .map(|_| gpu.tessellate_timed(s, &options).expect("gpu").1.emit)
                        .sum::<Duration>()
                })
            });
            group.bench_with_input(
                BenchmarkId::new("gpu_with_readback", size),
                &segments,
                |b, s| b.iter(|| gpu.tessellate(s, &options).expect("gpu")),
            );
        }
        group.finish();
    }
    // The emit pass per thread mapping, against the write-only kernel, at 100,000 cubics.
    let Some(gpu) = &gpu else { return };
    let segments = random_cubics(100_000);
    let mut group = c.benchmark_group("emit_mapping");
    group.throughput(Throughput::Elements(segments.len() as u64));
    for (name, mapping) in [
        ("per_segment", EmitMapping::PerSegment),
        ("grouped_8", EmitMapping::Grouped),
        ("per_vertex", EmitMapping::PerVertex),
    ] {
        let t = GpuTessellator::new(gpu.context().clone())
            .expect("pipelines")
            .with_mapping(mapping);
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                (0..iters)
                    .map(|_| t.tessellate_timed(&segments, &options).expect("gpu").1.emit)
                    .sum::<Duration>()
            })
        });
    }
    group.bench_function("write_only_ceiling", |b| {
        b.iter_custom(|iters| {
            (0..iters)
                .map(|_| gpu.fill_ceiling(&segments, &options).expect("fill"))
                .sum::<Duration>()
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(2));
    targets = hot_paths
}
criterion_main!(benches);
