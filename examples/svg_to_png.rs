//! An SVG file to PNG: read with usvg (transforms applied), tessellated at a
//! quarter pixel, stroked on the GPU, rendered with 4× MSAA, encoded by `image`.
//!
//! `cargo run --release --features svg,png --example svg_to_png -- drawing.svg out.png [width]`

use casteljau::render::{RenderOptions, Renderer, StrokeStyle, Transform, joins};
use casteljau::tessellate::gpu::GpuTessellator;
use casteljau::{Subdivision, TessellationOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(input), Some(output)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: svg_to_png INPUT.svg OUTPUT.png [WIDTH]");
        std::process::exit(2);
    };
    let width: u32 = args.get(3).map_or(Ok(800), |w| w.parse())?;
    let scene = casteljau::io::read_svg(&std::fs::read(input)?, true)?;
    let view_box = scene.view_box.unwrap_or([0.0, 0.0, 100.0, 100.0]);
    let height = ((width as f64 * view_box[3] / view_box[2]).round() as u32).max(1);
    let view = Transform::fit(view_box, width, height);

    let gpu = GpuTessellator::from_env()?;
    let options =
        TessellationOptions::new(0.25 / view.scale[0] as f64)?.with_subdivision(Subdivision::Exact);
    let resident = gpu.tessellate_resident(&scene.segments, &options)?;
    let renderer = Renderer::new(gpu.context())?;
    let stroke = renderer.stroke(
        &resident,
        &joins(&scene.segments, &scene.paths),
        &view,
        &StrokeStyle::new(1.0),
    )?;
    let image = renderer.render_stroke(&stroke, &RenderOptions::new(width, height))?;
    image.write_png(std::io::BufWriter::new(std::fs::File::create(output)?))?;
    println!(
        "{} segments, {} vertices: wrote {output} ({width} × {height})",
        scene.segments.len(),
        resident.vertex_count
    );
    Ok(())
}
