//! casteljau tessellates parametric curve segments — Bézier curves of any degree
//! and cubic Hermite curves, in 2D or 3D — into polylines with a guaranteed error
//! bound, on the GPU through wgpu and on the CPU in f64.
//!
//! The f64 reference geometry lives in [`curve`] (re-exported flat):
//!
//! ```
//! use casteljau::glam::DVec3;
//! use casteljau::{Bezier, Curve, Hermite};
//!
//! let cubic = Bezier::from_2d(&[[0.0, 0.0], [2.0, 2.0], [6.0, 4.0], [8.0, 2.0]])?;
//! // Three evaluations that must agree: Q(1/4) = (29/16, 23/16).
//! let p = cubic.eval_de_casteljau(0.25);
//! assert_eq!(p, DVec3::new(29.0 / 16.0, 23.0 / 16.0, 0.0));
//! assert!((cubic.eval_bernstein(0.25) - p).length() < 1e-14);
//! assert!((cubic.eval_matrix(0.25) - p).length() < 1e-14);
//!
//! // The same curve in Hermite form, and back.
//! let h: Hermite = cubic.to_hermite()?;
//! assert_eq!(h.to_bezier(), cubic);
//! # Ok::<(), casteljau::Error>(())
//! ```

pub mod curve;
mod error;

/// The glam this crate's geometry is written in (`DVec3` points), so that a caller
/// names the same version: `casteljau::glam::DVec3`.
pub use glam;
/// The wgpu this crate's GPU tessellator runs on (the `Device`, `Queue` and
/// `Buffer`s it takes and returns), so that a renderer names the same version.
pub use wgpu;

pub use crate::curve::continuity::{Bridge, Continuity, Extension, Joint};
pub use crate::curve::{Bezier, Curve, EndDerivatives, Hermite};
pub use crate::error::{Error, Result};
#[doc(hidden)]
pub use crate::error::{Readable, ReadableF32};
pub mod render;
pub mod tessellate;

pub use crate::tessellate::{
    DEFAULT_MAX_LEVEL, DEFAULT_MAX_VERTICES, Segment, SegmentRange, Subdivision, Tessellation,
    TessellationOptions, finest_tolerance, finest_tolerance_within, level_for, parameter,
    pieces_for, tessellate_cpu, tessellate_cpu_f32_into, tessellate_cpu_into,
    tessellate_cpu_vertices_into,
};

/// The README's example runs as a doctest, so the README cannot drift from the code.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
#[cfg(feature = "io")]
pub mod io;
