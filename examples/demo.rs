//! Evaluates a few curves with the f64 reference and tessellates them on the GPU
//! (lavapipe where there is no GPU) and on the CPU.

use casteljau::tessellate::gpu::GpuTessellator;
use casteljau::{Bezier, Curve, Hermite, Segment, TessellationOptions, tessellate_cpu};
use glam::DVec3;

fn main() -> Result<(), casteljau::Error> {
    let cubic = Bezier::from_2d(&[[0.0, 0.0], [0.0, 100.0], [100.0, 100.0], [100.0, 0.0]])?;
    let quintic = Bezier::from_2d(&[
        [0.0, 0.0],
        [20.0, 60.0],
        [40.0, -60.0],
        [60.0, 60.0],
        [80.0, -60.0],
        [100.0, 0.0],
    ])?;
    let helix = Hermite::try_new(
        DVec3::new(10.0, 0.0, 0.0),
        DVec3::new(-10.0, 0.0, 5.0),
        DVec3::new(0.0, 30.0, 5.0),
        DVec3::new(0.0, -30.0, 5.0),
    )?;
    for t in [0.0, 0.25, 0.5, 1.0] {
        println!(
            "t = {t:4}: cubic {:>28}  quintic {:>28}  hermite {:>28}",
            format!("{:.3}", cubic.eval(t)),
            format!("{:.3}", quintic.eval(t)),
            format!("{:.3}", helix.eval(t)),
        );
    }
    let batch: Vec<Segment> = vec![cubic.into(), quintic.into(), helix.into()];
    let options = TessellationOptions::new(0.25)?;
    let tess = tessellate_cpu(&batch, &options)?;
    for (i, r) in tess.segments.iter().enumerate() {
        println!(
            "segment {i}: level {} -> {} vertices, max|Q''| = {:.3}",
            r.level,
            r.count,
            batch[i].max_second_derivative()
        );
    }
    println!(
        "{} vertices in all at tolerance {}",
        tess.vertices.len(),
        options.tolerance
    );
    match GpuTessellator::from_env() {
        Ok(gpu) => {
            let name = gpu
                .context()
                .adapter_info()
                .map_or("?".into(), |i| i.name.clone());
            let g = gpu.tessellate(&batch, &options)?;
            let worst = g
                .vertices
                .iter()
                .zip(&tess.vertices)
                .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0f32, f32::max))
                .fold(0.0f32, f32::max);
            println!(
                "GPU ({name}): {} vertices, same ranges as the CPU: {}, largest difference {worst:e}",
                g.vertices.len(),
                g.segments == tess.segments
            );
        }
        Err(e) => println!("no GPU: {e}"),
    }
    Ok(())
}
