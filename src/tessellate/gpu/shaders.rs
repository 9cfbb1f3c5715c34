//! WGSL sources, each pass with the shared snippet prepended.

use super::VertexLayout;

/// `Range` and `linear_index`, shared by every pass (the render passes too).
pub const RANGES: &str = include_str!("../../../shaders/ranges.wgsl");
/// Types shared by the tessellation passes, `RANGES` included.
pub const COMMON: &str = concat!(
    include_str!("../../../shaders/ranges.wgsl"),
    include_str!("../../../shaders/common.wgsl")
);
/// The count's and emit's input textures (bindings 1 and 2) and their loads.
const INPUT: &str = include_str!("../../../shaders/input.wgsl");
/// Count pass (pow2 and exact).
pub const COUNT: &str = concat!(
    include_str!("../../../shaders/ranges.wgsl"),
    include_str!("../../../shaders/common.wgsl"),
    include_str!("../../../shaders/input.wgsl"),
    include_str!("../../../shaders/count.wgsl"),
    include_str!("../../../shaders/adaptive_stub.wgsl")
);
/// Count pass of adaptive mode (placements; built on first use).
pub const COUNT_ADAPTIVE: &str = concat!(
    include_str!("../../../shaders/ranges.wgsl"),
    include_str!("../../../shaders/common.wgsl"),
    include_str!("../../../shaders/input.wgsl"),
    include_str!("../../../shaders/placement.wgsl"),
    include_str!("../../../shaders/count.wgsl"),
    include_str!("../../../shaders/adaptive.wgsl")
);
/// Adaptive mode's placements (count and emit).
const PLACEMENT: &str = include_str!("../../../shaders/placement.wgsl");
/// Scan pass.
pub const SCAN: &str = concat!(
    include_str!("../../../shaders/ranges.wgsl"),
    include_str!("../../../shaders/scan.wgsl")
);
const EMIT: &str = include_str!("../../../shaders/emit.wgsl");
/// The emit's placed parameters (adaptive mode's pipelines).
const EMIT_PLACED: &str = include_str!("../../../shaders/emit_placed.wgsl");
/// The emit's stubs for them (pow2 and exact).
const EMIT_UNIFORM: &str = include_str!("../../../shaders/emit_uniform.wgsl");
/// The per-segment emit's other degrees than 3: any.
const EMIT_DEGREES_ANY: &str = include_str!("../../../shaders/emit_degrees_any.wgsl");
/// The same for batches of degree 3 at most: lines and quadratics.
const EMIT_DEGREES_LOW: &str = include_str!("../../../shaders/emit_degrees_low.wgsl");
/// The same for batches of cubics alone: none.
const EMIT_DEGREES_CUBIC: &str = include_str!("../../../shaders/emit_degrees_cubic.wgsl");

/// The degrees a batch (or chunk) holds, for the count's and emit's
/// pipelines: they leave out the code of the others (on lavapipe an untaken
/// branch's code costs every invocation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Degrees {
    /// Cubics alone (Bézier or Hermite).
    Cubic,
    /// Degree 3 at most: lines, quadratics and cubics.
    Low,
    /// Any degree, 1 to 7.
    Any,
}

impl Degrees {
    /// Every kind, the widest last.
    pub const ALL: [Degrees; 3] = [Degrees::Cubic, Degrees::Low, Degrees::Any];

    /// The count's `DEGREES` constant (shaders/count.wgsl).
    pub(crate) fn constant(self) -> f64 {
        match self {
            Degrees::Cubic => 0.0,
            Degrees::Low => 1.0,
            Degrees::Any => 2.0,
        }
    }

    /// The degrees of segments taking `least` to `most` control points.
    pub fn of_points(least: usize, most: usize) -> Degrees {
        if least == 4 && most == 4 {
            Degrees::Cubic
        } else if most <= 4 {
            Degrees::Low
        } else {
            Degrees::Any
        }
    }
}
/// What a chunk holds that its pipelines may leave the code of others out for:
/// its degrees, and whether it is planar (every z it holds, of its points,
/// origins, starts and ends, is +0: [`emit`]), which is then packed in the
/// planar layout (src/tessellate/gpu/layout.rs `PackPlan`, read with
/// shaders/input.wgsl `PLANAR`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Contents {
    /// The degrees of its segments.
    pub degrees: Degrees,
    /// Whether every z it holds is +0, packed in the planar layout.
    pub planar: bool,
}

impl Contents {
    /// Anything: the caller's buffers, whose contents may change.
    pub const ANY: Contents = Contents {
        degrees: Degrees::Any,
        planar: false,
    };

    /// The count's and emit's `PLANAR` constant (shaders/input.wgsl).
    pub(crate) fn planar_constant(self) -> f64 {
        f64::from(u8::from(self.planar))
    }
}
const FILL: &str = include_str!("../../../shaders/fill.wgsl");
/// The emit's and the ceiling's counts and offsets (bindings 3 and 5).
const SEGMENT_TEXELS: &str = include_str!("../../../shaders/segment_texels.wgsl");
/// The emit's control points: x, y and z.
const POINTS_XYZ: &str = include_str!("../../../shaders/points_xyz.wgsl");
/// x and y only (output layout vec2).
const POINTS_XY: &str = include_str!("../../../shaders/points_xy.wgsl");

/// The `store` function and vertex binding of `layout`, at `binding`.
fn store(layout: VertexLayout, binding: u32) -> String {
    let source = match layout {
        VertexLayout::Vec4 => include_str!("../../../shaders/store_vec4.wgsl"),
        VertexLayout::Vec3 => include_str!("../../../shaders/store_vec3.wgsl"),
        VertexLayout::Vec2 => include_str!("../../../shaders/store_vec2.wgsl"),
    };
    source.replace("VERTICES", &binding.to_string())
}

/// Emit pass storing vertices in `layout` (binding 6), for adaptive mode
/// (`placed`: with the placed parameters) or for pow2 and exact, for chunks of
/// `contents`: of its degrees (its per-segment mapping takes no others), and where
/// planar (every z of the chunk +0, in the planar layout: the pipeline's `PLANAR`
/// constant), in vec3 and vec4 too loading x and y alone and writing z as +0, the
/// same bits (on lavapipe the z loads and arithmetic cost the vec4 emit about a
/// fifth).
pub fn emit(layout: VertexLayout, placed: bool, contents: Contents) -> String {
    let Contents { degrees, planar } = contents;
    let placement = if placed { EMIT_PLACED } else { EMIT_UNIFORM };
    let degrees = match degrees {
        Degrees::Cubic => EMIT_DEGREES_CUBIC,
        Degrees::Low => EMIT_DEGREES_LOW,
        Degrees::Any => EMIT_DEGREES_ANY,
    };
    let points = match layout {
        VertexLayout::Vec2 => POINTS_XY,
        VertexLayout::Vec3 | VertexLayout::Vec4 if planar => POINTS_XY,
        VertexLayout::Vec3 | VertexLayout::Vec4 => POINTS_XYZ,
    };
    format!(
        "{COMMON}{}{INPUT}{points}{SEGMENT_TEXELS}{PLACEMENT}{EMIT}{placement}{degrees}",
        store(layout, 6)
    )
}

/// The store-only ceiling kernel in `layout` (benches; binding 6, as the emit's).
pub fn fill(layout: VertexLayout) -> String {
    format!("{COMMON}{}{SEGMENT_TEXELS}{FILL}", store(layout, 6))
}

/// Every shader with its name.
pub fn all() -> Vec<(String, String)> {
    let mut all = vec![
        ("count".to_string(), COUNT.to_string()),
        ("count adaptive".to_string(), COUNT_ADAPTIVE.to_string()),
        ("scan".to_string(), SCAN.to_string()),
    ];
    for layout in VertexLayout::ALL {
        for placed in [false, true] {
            for degrees in Degrees::ALL {
                for planar in [false, true] {
                    let name = format!(
                        "emit {}{}{}{}",
                        layout.name(),
                        if placed { " adaptive" } else { "" },
                        match degrees {
                            Degrees::Cubic => " cubics",
                            Degrees::Low => " degree ≤ 3",
                            Degrees::Any => "",
                        },
                        if planar { " planar" } else { "" }
                    );
                    all.push((name, emit(layout, placed, Contents { degrees, planar })));
                }
            }
        }
        all.push((format!("fill {}", layout.name()), fill(layout)));
    }
    all
}
