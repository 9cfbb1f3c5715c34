//! Throughput of casteljau's tessellators on fixed-seed workloads, medians over
//! repeated runs in one process: `cargo bench --bench compare`.

use std::time::{Duration, Instant};

use casteljau::tessellate::gpu::{EmitMapping, GpuTessellator};
use casteljau::{Bezier, Segment, Subdivision, TessellationOptions, tessellate_cpu};
use glam::DVec3;

/// SplitMix64, fixed seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Random 2D cubics: start in a 1000 × 1000 square, control points within ±50.
fn random_cubics(count: usize, seed: u64) -> Vec<Segment> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|_| {
            let (x, y) = (rng.range(0.0, 1000.0), rng.range(0.0, 1000.0));
            let pts = (0..4)
                .map(|_| DVec3::new(x + rng.range(-50.0, 50.0), y + rng.range(-50.0, 50.0), 0.0))
                .collect();
            Segment::Bezier(Bezier::new(pts).expect("finite"))
        })
        .collect()
}

fn median(mut samples: Vec<Duration>) -> Duration {
    samples.sort();
    samples[samples.len() / 2]
}

fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> Duration {
    f(); // warm-up
    median(
        (0..runs)
            .map(|_| {
                let start = Instant::now();
                std::hint::black_box(f());
                start.elapsed()
            })
            .collect(),
    )
}

struct Row {
    what: String,
    mode: &'static str,
    segments: usize,
    vertices: usize,
    seconds: f64,
}

fn print(rows: &[Row]) {
    println!("| what | mode | segments | vertices | median ms | segments/s | vertices/s |");
    println!("|---|---|---:|---:|---:|---:|---:|");
    for r in rows {
        println!(
            "| {} | {} | {} | {} | {:.2} | {:.3e} | {:.3e} |",
            r.what,
            r.mode,
            r.segments,
            r.vertices,
            r.seconds * 1e3,
            r.segments as f64 / r.seconds,
            r.vertices as f64 / r.seconds
        );
    }
}

fn main() {
    let runs = 15;
    let segments = random_cubics(100_000, 0x5eed);
    let gpu = match GpuTessellator::from_env() {
        Ok(g) => Some(g),
        Err(e) => {
            eprintln!("no GPU adapter, GPU rows skipped: {e}");
            None
        }
    };
    if let Some(info) = gpu.as_ref().and_then(|g| g.context().adapter_info()) {
        println!("adapter: {} ({:?})", info.name, info.backend);
    }
    let mut rows = Vec::new();
    for (mode, subdivision) in [("pow2", Subdivision::Pow2), ("exact", Subdivision::Exact)] {
        let options = TessellationOptions::new(0.25)
            .expect("tolerance")
            .with_subdivision(subdivision);
        let cpu = tessellate_cpu(&segments, &options).expect("cpu");
        let vertices = cpu.vertices.len();
        let mut row = |what: &str, d: Duration| {
            rows.push(Row {
                what: what.into(),
                mode,
                segments: segments.len(),
                vertices,
                seconds: d.as_secs_f64(),
            })
        };
        row(
            "casteljau-cpu (f64 reference)",
            time(5, || tessellate_cpu(&segments, &options)),
        );
        let Some(gpu) = &gpu else { continue };
        row(
            "casteljau-gpu resident (upload + compute)",
            time(runs, || {
                gpu.tessellate_resident(&segments, &options).expect("gpu")
            }),
        );
        row(
            "casteljau-gpu with readback",
            time(runs, || gpu.tessellate(&segments, &options).expect("gpu")),
        );
        // Emit pass alone per thread mapping, against the write-only kernel.
        for (name, mapping) in [
            ("emit pass, per segment", EmitMapping::PerSegment),
            ("emit pass, 8 per segment", EmitMapping::Grouped),
            ("emit pass, per vertex", EmitMapping::PerVertex),
        ] {
            let t = GpuTessellator::new(gpu.context().clone())
                .expect("pipelines")
                .with_mapping(mapping);
            let mut emit = Vec::new();
            t.tessellate_resident_timed(&segments, &options)
                .expect("gpu");
            for _ in 0..runs {
                let (_, timings) = t
                    .tessellate_resident_timed(&segments, &options)
                    .expect("gpu");
                emit.push(timings.emit);
            }
            row(name, median(emit));
        }
        let mut fill = Vec::new();
        gpu.fill_ceiling(&segments, &options).expect("fill");
        for _ in 0..runs {
            fill.push(gpu.fill_ceiling(&segments, &options).expect("fill"));
        }
        row("write-only fill kernel (same bytes)", median(fill));
        let mut phases = Vec::new();
        for _ in 0..runs {
            phases.push(gpu.tessellate_timed(&segments, &options).expect("gpu").1);
        }
        phases.sort_by_key(|p| p.emit);
        let p = phases[phases.len() / 2];
        println!(
            "phases ({mode}, run with the median emit): upload {:.2} ms, count+scan {:.2} ms, emit {:.2} ms, readback {:.2} ms",
            p.upload.as_secs_f64() * 1e3,
            p.count_scan.as_secs_f64() * 1e3,
            p.emit.as_secs_f64() * 1e3,
            p.readback.as_secs_f64() * 1e3
        );
    }
    println!("\n100,000 random cubics, tolerance 0.25, medians of {runs} runs\n");
    print(&rows);
}
