//! GPU-side structs (mirrors of `shaders/common.wgsl`) and the packing of a batch
//! into them.

use super::shaders::{Contents, Degrees};
use crate::curve::Curve;
use crate::error::{Error, Result};
use crate::tessellate::{
    MAX_DEGREE, Segment, Subdivision, TessellationOptions, budget, run_parallel,
};
use bytemuck::{Pod, Zeroable};
use std::ops::Range;

/// WGSL `Segment`: a prepared segment's header ([`budget::Prepared`]): the origin
/// its control points are relative to, where they start in the points array, its
/// end points as written, its degree.
///
/// [`budget::Prepared`]: crate::tessellate::budget::Prepared
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuSegment {
    /// Local origin (the f32 centre of the control points' bounding box).
    pub origin: [f32; 3],
    /// Index of the first control point in the points array.
    pub first_point: u32,
    /// The first vertex: `P0` rounded to f32.
    pub start: [f32; 3],
    /// Bits 0..7: the degree (1–7).
    pub info: u32,
    /// The last vertex: `Pn` rounded to f32.
    pub end: [f32; 3],
    /// Padding to 48 bytes.
    pub _pad: u32,
}

/// A planar chunk's header (every z it holds +0: 2D input), two
/// texels where [`GpuSegment`] takes three, read by shaders/input.wgsl with
/// `PLANAR`: x and y of the origin, start and end, then where the control points
/// start (an even index: a cubic's four points are two texels) and the degree.
/// Its control points are `[x, y]`, 8 bytes each, two to a texel.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuPlanarSegment {
    /// Local origin, x and y.
    pub origin: [f32; 2],
    /// The first vertex, x and y.
    pub start: [f32; 2],
    /// The last vertex, x and y.
    pub end: [f32; 2],
    /// Index of the first control point (even).
    pub first_point: u32,
    /// Bits 0..7: the degree (1–7).
    pub info: u32,
}

/// WGSL `Params`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuParams {
    /// Segments in this chunk.
    pub segment_count: u32,
    /// Added to every range's `first`.
    pub vertex_base: u32,
    /// 0 = pow2, 1 = exact.
    pub mode: u32,
    /// Highest level allowed.
    pub max_level: u32,
    /// Tolerance in f32.
    pub tolerance: f32,
    /// Vertex total of the window (per-vertex emit only).
    pub vertex_total: u32,
    /// Emit: the window's first segment within the chunk.
    pub segment_start: u32,
    /// Emit: the window's first vertex within the chunk.
    pub vertex_start: u32,
    /// Emit: the vertices the output buffer holds (a segment ending past it
    /// writes nothing).
    pub vertex_capacity: u32,
    /// Emit: 1 in the count's submission (a chunk over the capacity writes
    /// nothing).
    pub speculative: u32,
    /// Count: 0 computes each segment's tolerance-independent bound, 1 loads
    /// it, packed with the segments (`stored_bound`, in this module). (The
    /// count's pipeline is built with this as its `BOUNDS` constant and reads
    /// that; the field records it.)
    pub bounds: u32,
    /// Adaptive mode: where the placements start in the levels buffer (words:
    /// one level per segment of its capacity, rounded up to a whole texel of
    /// four; then 16 words per segment).
    pub placement_base: u32,
    /// Count: the control points the chunk's points buffer holds (a segment of
    /// the caller's buffers whose points run past them is refused).
    pub point_count: u32,
}

/// How the emit pass stores each vertex in a vertex buffer.
///
/// The buffer is a tightly packed array of `f32`: `[x, y, z, t]` (16 bytes),
/// `[x, y, z]` (12 bytes) or `[x, y]` (8 bytes) per vertex. `t` is the vertex's
/// parameter on its segment; 2D input has `z = 0`. Renderers rarely want `t`:
/// [`VertexLayout::Vec2`] halves the bytes written and drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum VertexLayout {
    /// `[x, y, z, t]`, 16 bytes (the default; what [`Tessellation`] holds).
    ///
    /// [`Tessellation`]: crate::Tessellation
    #[default]
    Vec4,
    /// `[x, y, z]`, 12 bytes.
    Vec3,
    /// `[x, y]`, 8 bytes.
    Vec2,
}

impl VertexLayout {
    /// Every layout.
    pub const ALL: [VertexLayout; 3] = [VertexLayout::Vec4, VertexLayout::Vec3, VertexLayout::Vec2];

    /// Bytes per vertex.
    pub fn stride(self) -> u64 {
        4 * self.components() as u64
    }

    /// `f32` components per vertex.
    pub fn components(self) -> usize {
        match self {
            VertexLayout::Vec4 => 4,
            VertexLayout::Vec3 => 3,
            VertexLayout::Vec2 => 2,
        }
    }

    /// Its name: `"vec4"`, `"vec3"` or `"vec2"`.
    pub fn name(self) -> &'static str {
        match self {
            VertexLayout::Vec4 => "vec4",
            VertexLayout::Vec3 => "vec3",
            VertexLayout::Vec2 => "vec2",
        }
    }
}

/// WGSL `Range` (the emit stores it as a `vec4<u32>` of the same words): first
/// vertex, count, level, padding.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct GpuRange {
    /// First vertex: in a resident chunk ([`GpuChunk::ranges`](super::GpuChunk)),
    /// from the start of that chunk's vertex buffer; as read back, from the start
    /// of the whole output.
    pub first: u32,
    /// Vertex count.
    pub count: u32,
    /// Pow2 level.
    pub level: u32,
    /// Padding.
    pub _pad: u32,
}

/// WGSL `ScanParams`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct ScanParams {
    /// Number of values in this level.
    pub n: u32,
    /// 1: the level's largest value goes into the status' `max_count` (the first
    /// level: the largest vertex count of one segment).
    pub track_max: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}

/// WGSL `Status` (count.wgsl): vertex total, least exceeding segment.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct GpuStatus {
    /// Total vertices of the chunk.
    pub total: u32,
    /// Least index of a segment over max_level, `u32::MAX` if none.
    pub first_exceeding: u32,
    /// Least index of a segment whose f32 error bound reaches the tolerance,
    /// `u32::MAX` if none.
    pub first_too_fine: u32,
    /// The largest vertex count of one segment.
    pub max_count: u32,
}

/// A batch (or a chunk of one) packed for upload.
#[derive(Debug, Clone, Default)]
pub struct Packed {
    /// One header per segment.
    pub segments: Vec<GpuSegment>,
    /// Bézier control points relative to their segment's origin, `w = 0`.
    pub points: Vec<[f32; 4]>,
}

/// Bézier segments of one degree with `f32` control points, as renderers hold
/// them: `points` is `[x0, y0, x1, y1, …]` (2D) or `[x0, y0, z0, …]` (3D),
/// `degree + 1` points per segment, segment after segment. A slice of `#[repr(C)]`
/// Pod structs casts to it with `bytemuck::cast_slice`.
///
/// No `f64` [`Segment`] is built: each segment is prepared from its points
/// (converted to `f64` exactly) as [`budget::prepare`] prepares a [`Segment`], so
/// both give the same packed form, counts and vertices.
///
/// Built by [`BezierF32::new`] (or `new_2d`, `new_3d`), which checks the
/// dimension, the degree and the length; its fields are private so that nothing
/// skips those checks (a degree of 8 or a dimension of 4 would misread the points).
///
/// [`budget::prepare`]: crate::tessellate::budget::prepare
#[derive(Debug, Clone, Copy)]
pub struct BezierF32<'a> {
    points: &'a [f32],
    dimension: usize,
    degree: usize,
}

impl<'a> BezierF32<'a> {
    /// The control points' coordinates.
    pub fn points(&self) -> &'a [f32] {
        self.points
    }

    /// 2 or 3.
    pub fn dimension(&self) -> usize {
        self.dimension
    }

    /// 1 (lines) to 7.
    pub fn degree(&self) -> usize {
        self.degree
    }

    /// 2D segments of `degree` (1..=7) from `[x, y]` points.
    pub fn new_2d(points: &'a [[f32; 2]], degree: usize) -> Result<Self> {
        Self::new(bytemuck::cast_slice(points), 2, degree)
    }

    /// 3D segments of `degree` (1..=7) from `[x, y, z]` points.
    pub fn new_3d(points: &'a [[f32; 3]], degree: usize) -> Result<Self> {
        Self::new(bytemuck::cast_slice(points), 3, degree)
    }

    /// Segments of `degree` (1..=7) in `dimension` (2 or 3) from flat coordinates,
    /// whose length must be a whole number of segments.
    pub fn new(points: &'a [f32], dimension: usize, degree: usize) -> Result<Self> {
        if !(2..=3).contains(&dimension) {
            return Err(Error::InvalidArgument(format!(
                "dimension must be 2 or 3, got {dimension}"
            )));
        }
        if degree > MAX_DEGREE {
            // The error of a `Segment` of that degree.
            return Err(Error::DegreeTooHigh {
                operation: "tessellation",
                max: MAX_DEGREE,
                got: degree,
            });
        }
        if degree == 0 {
            return Err(Error::InvalidArgument(format!(
                "degree must be 1 to {MAX_DEGREE}, got 0"
            )));
        }
        let per = dimension * (degree + 1);
        if points.len() % per != 0 {
            return Err(Error::InvalidArgument(format!(
                "{} coordinates are not a whole number of segments of {per} \
                 (degree {degree}, dimension {dimension})",
                points.len()
            )));
        }
        Ok(BezierF32 {
            points,
            dimension,
            degree,
        })
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.points.len() / (self.dimension * (self.degree + 1))
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Segment `i`'s four control points in f64 (exact), z = 0 in 2D, if the
    /// batch is of cubics.
    #[inline]
    pub(crate) fn cubic(&self, i: usize) -> Option<[glam::DVec3; 4]> {
        if self.degree != 3 {
            return None;
        }
        // (Through fixed-size arrays: one bounds check, not twelve.)
        let point = |c: &[f32]| {
            let z = c.get(2).map_or(0.0, |&z| z as f64);
            glam::DVec3::new(c[0] as f64, c[1] as f64, z)
        };
        Some(if self.dimension == 2 {
            let c: &[[f32; 2]; 4] = bytemuck::cast_slice(&self.points[i * 8..][..8])
                .try_into()
                .expect("four points");
            c.map(|c| point(&c))
        } else {
            let c: &[[f32; 3]; 4] = bytemuck::cast_slice(&self.points[i * 12..][..12])
                .try_into()
                .expect("four points");
            c.map(|c| point(&c))
        })
    }

    /// Segment `i`'s control points in f64 (exact), z = 0 in 2D, with their
    /// coordinates as given.
    fn control_points(&self, i: usize) -> impl Iterator<Item = (glam::DVec3, &'a [f32])> {
        let per = self.dimension * (self.degree + 1);
        self.points[i * per..(i + 1) * per]
            .chunks_exact(self.dimension)
            .map(|c| {
                let z = c.get(2).map_or(0.0, |&z| z as f64);
                (glam::DVec3::new(c[0] as f64, c[1] as f64, z), c)
            })
    }
}

/// What can be packed: a batch of segments, by index.
pub(crate) trait PackSource: Sync {
    fn len(&self) -> usize;
    /// Control points segment `i` takes in the points array.
    fn points_of(&self, i: usize) -> usize;
    /// Segment `i` prepared; errors are the segment's own (not yet indexed).
    fn prepare(&self, i: usize) -> Result<budget::Prepared>;
    /// Segment `i` as an f64 [`Segment`] (for the CPU mirror in errors).
    fn segment(&self, i: usize) -> Result<Segment>;
    /// Segment `i` prepared, where it is a cubic in the plane z = +0 that
    /// [`budget::prepare_planar_cubic`] takes (what [`PackSource::prepare`] gives
    /// it, in two dimensions); `None` otherwise.
    #[inline(always)]
    fn planar_cubic(&self, _i: usize) -> Option<budget::PlanarCubic> {
        None
    }
    /// [`pack_part`] of this source, with the plan's header and point sizes as
    /// constants. A method, so that a `dyn PackSource` is dispatched once a
    /// part and the calls for each segment are static, inlined: through the
    /// `dyn`, each segment's [`PackSource::planar_cubic`] was an indirect call
    /// whose result came back through the stack, its reload the packing's
    /// hottest instruction.
    fn pack_part(
        &self,
        range: Range<usize>,
        first: usize,
        plan: &PartPlan<'_>,
        name: &(dyn Fn(usize) -> usize + Sync),
        views: Views<'_>,
    ) -> Result<Option<Shape>> {
        if plan.planar {
            pack_part::<Self, 32, 8>(self, range, first, plan, name, views)
        } else {
            pack_part::<Self, 48, 16>(self, range, first, plan, name, views)
        }
    }
}

impl PackSource for &[Segment] {
    fn len(&self) -> usize {
        <[Segment]>::len(self)
    }
    fn points_of(&self, i: usize) -> usize {
        packed_points(&self[i])
    }
    fn prepare(&self, i: usize) -> Result<budget::Prepared> {
        budget::prepare(&self[i])
    }
    fn segment(&self, i: usize) -> Result<Segment> {
        Ok(self[i].clone())
    }
    #[inline(always)]
    fn planar_cubic(&self, i: usize) -> Option<budget::PlanarCubic> {
        budget::prepare_planar_cubic(&self[i])
    }
}

impl PackSource for BezierF32<'_> {
    fn len(&self) -> usize {
        BezierF32::len(self)
    }
    fn points_of(&self, _: usize) -> usize {
        self.degree + 1
    }
    fn prepare(&self, i: usize) -> Result<budget::Prepared> {
        let mut geometry = [glam::DVec3::ZERO; MAX_DEGREE + 1];
        for (k, (g, (p, c))) in geometry.iter_mut().zip(self.control_points(i)).enumerate() {
            if c.iter().any(|x| !x.is_finite()) {
                // The error of a `Segment` with that point.
                return Err(Error::NonFinite {
                    what: format!("control point {k} {c:?}"),
                });
            }
            *g = p;
        }
        budget::prepare_points(&geometry[..=self.degree], |k| format!("control point {k}"))
    }
    fn segment(&self, i: usize) -> Result<Segment> {
        Ok(crate::Bezier::new(self.control_points(i).map(|(p, _)| p).collect())?.into())
    }
    #[inline(always)]
    fn planar_cubic(&self, i: usize) -> Option<budget::PlanarCubic> {
        // (A coordinate that is not finite is not within range: `prepare`'s, for
        // its error.)
        budget::prepare_planar_cubic_points(&self.cubic(i)?)
    }
}

/// Packs `segments` in their prepared form ([`budget::prepare`]: degree ≤ 7,
/// finite, within f32 range; Hermite as cubic Bézier); `index_base` is the index
/// of `segments[0]` in the caller's batch, for errors. On an invalid segment the
/// error is the first one in batch order. Large batches are packed on all cores.
///
/// [`budget::prepare`]: crate::tessellate::budget::prepare
pub fn pack(segments: &[Segment], index_base: usize, out: &mut Packed) -> Result<()> {
    let plan = PackPlan::new(&segments, 0..segments.len(), false);
    pack_planned(segments, &plan, index_base, out).map(|_| ())
}

/// [`pack_into`] with `plan` into `out`, resized to the plan.
fn pack_planned(
    segments: &[Segment],
    plan: &PackPlan,
    index_base: usize,
    out: &mut Packed,
) -> Result<Packing> {
    debug_assert!(!plan.planar, "`Packed` holds the wide layout");
    out.segments.clear();
    out.points.clear();
    out.segments.resize(segments.len(), GpuSegment::zeroed());
    out.points.resize(plan.points, [0.0; 4]);
    // The parts' views, split off in order.
    let mut headers = bytemuck::cast_slice_mut::<GpuSegment, u8>(&mut out.segments);
    let mut points = bytemuck::cast_slice_mut::<[f32; 4], u8>(&mut out.points);
    pack_into(&segments, plan, index_base, |h, p, _| {
        let (part, rest) = std::mem::take(&mut headers).split_at_mut((h.end - h.start) as usize);
        headers = rest;
        let (points_part, rest) =
            std::mem::take(&mut points).split_at_mut((p.end - p.start) as usize);
        points = rest;
        Ok((part, points_part))
    })
}

/// How a range of the batch is packed: its parts (one per thread, for large
/// ranges), each with the index of its first point, the range's point total, and
/// its layout: [`GpuSegment`] headers and `[f32; 4]` points, or planar
/// ([`GpuPlanarSegment`] and `[x, y]` points, each segment's from an even index:
/// 80 bytes a cubic with its bound, against 128), which packing gives up at the
/// first z that is not +0 ([`Packing::Again`]).
/// A plan from [`PackPlan::new`] packs the points back to back; counting them
/// reads every segment (about 15 ms for 1M `Segment`s on one core), done once, on
/// all cores, for both the buffer's size and the parts. One from
/// [`PackPlan::strided`] reads nothing: it gives every segment the room of a
/// cubic's points.
pub(crate) struct PackPlan {
    /// The range of the batch.
    pub range: Range<usize>,
    /// The parts in order: segments, and the index of the first point.
    parts: Vec<(Range<usize>, usize)>,
    /// Control points the range takes in the points array (room for them, for a
    /// strided plan).
    pub points: usize,
    /// `Some(k)`: room for `k` points per segment, segment `i`'s (of the range)
    /// from point `k·i` on, the slots past its degree zero.
    stride: Option<usize>,
    /// The planar layout.
    pub planar: bool,
}

/// The room a strided plan gives each segment: a cubic's points.
pub(crate) const STRIDE: usize = 4;

/// The points' room of a segment of `points` points: in the planar layout a
/// whole number of texels (two points each), so that every segment's first
/// point is even.
fn point_room(points: usize, planar: bool) -> usize {
    if planar {
        points.next_multiple_of(2)
    } else {
        points
    }
}

/// Bytes per header in a layout ([`PackPlan::planar`]).
pub(crate) fn header_bytes(planar: bool) -> u64 {
    if planar {
        std::mem::size_of::<GpuPlanarSegment>() as u64
    } else {
        std::mem::size_of::<GpuSegment>() as u64
    }
}

/// Bytes per control point in a layout.
pub(crate) fn point_bytes(planar: bool) -> u64 {
    if planar { 8 } else { 16 }
}

/// What [`pack_into`] did: packed the range (what it holds, [`Contents`]), or
/// gave up on the plan (what was written is then of no use).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Packing {
    Done(Contents),
    Again(Again),
}

/// Why a plan was given up: a segment of more points than a strided plan's
/// room, or a z that is not +0 in a planar plan (both can be met, by different
/// parts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Again {
    pub wider: bool,
    pub off_plane: bool,
}

/// The flags of [`Again`], raised by the part that meets the segment (the others
/// stop when they see one).
const WIDER: u8 = 1;
const OFF_PLANE: u8 = 2;

impl PackPlan {
    pub(crate) fn new<S: PackSource + ?Sized>(
        segments: &S,
        range: Range<usize>,
        planar: bool,
    ) -> Self {
        let ranges = Self::part_ranges(&range);
        let count = |r: Range<usize>| {
            r.map(|i| point_room(segments.points_of(i), planar))
                .sum::<usize>()
        };
        let counts = run_parallel(ranges.clone(), count);
        let mut points = 0;
        let mut parts = Vec::with_capacity(ranges.len());
        for (r, sum) in ranges.into_iter().zip(counts) {
            parts.push((r, points));
            points += sum;
        }
        PackPlan {
            range,
            parts,
            points,
            stride: None,
            planar,
        }
    }

    /// A plan that reads no segment: [`STRIDE`] points' room for each. Packing
    /// with it stops at a segment of more points (degree 4 or above), and the
    /// caller packs again with [`PackPlan::again`]. For the calls that pack a batch
    /// from the host every time (the plan's pass over the segments cost about a
    /// fifth of the packing), not for an upload kept on the GPU, whose lines and
    /// quadratics would keep the room they do not use.
    pub(crate) fn strided(range: Range<usize>, planar: bool) -> Self {
        let parts = Self::part_ranges(&range)
            .into_iter()
            .map(|r| {
                let first = (r.start - range.start) * STRIDE;
                (r, first)
            })
            .collect();
        PackPlan {
            points: range.len() * STRIDE,
            range,
            parts,
            stride: Some(STRIDE),
            planar,
        }
    }

    /// The plan to pack with after this one gave up (`again`): no longer planar
    /// where a z was off the plane, each segment's own points where one had more
    /// than its room.
    pub(crate) fn again<S: PackSource + ?Sized>(&self, segments: &S, again: Again) -> Self {
        let planar = self.planar && !again.off_plane;
        if again.wider || self.stride.is_none() {
            PackPlan::new(segments, self.range.clone(), planar)
        } else {
            PackPlan::strided(self.range.clone(), planar)
        }
    }

    /// Bytes per header: [`GpuSegment`]'s, or planar [`GpuPlanarSegment`]'s.
    pub(crate) fn header_bytes(&self) -> u64 {
        header_bytes(self.planar)
    }

    /// Bytes per control point: `[f32; 4]`, or planar `[f32; 2]`.
    pub(crate) fn point_bytes(&self) -> u64 {
        point_bytes(self.planar)
    }

    /// The parts of `range`: one per core (at most 8) for 65,536 segments and
    /// above, else one.
    fn part_ranges(range: &Range<usize>) -> Vec<Range<usize>> {
        let n = range.len();
        let threads = if n >= 1 << 16 {
            crate::tessellate::cores().min(8)
        } else {
            1
        };
        let part = n.div_ceil(threads).max(1);
        (range.start..range.end)
            .step_by(part)
            .map(|start| start..(start + part).min(range.end))
            .collect()
    }
}

/// One part's views: its headers, points and, where the count is to load them,
/// its segments' bounds ([`stored_bound`]).
pub(crate) type Views<'a> = (
    wgpu::WriteOnly<'a, [u8]>,
    wgpu::WriteOnly<'a, [u8]>,
    Option<wgpu::WriteOnly<'a, [u8]>>,
);

/// Write-only views of one part's headers, points and bounds, lent to the
/// thread that packs the part (`wgpu::WriteOnly` itself cannot be sent) and
/// dropped on the calling thread.
pub(crate) trait PartViews: Send {
    fn views(&mut self) -> Views<'_>;
}

/// A writable view of buffer memory: mapped, or the queue's staging memory.
pub(crate) trait BufferView: Send {
    fn write_only(&mut self) -> wgpu::WriteOnly<'_, [u8]>;
}

impl BufferView for wgpu::BufferViewMut {
    fn write_only(&mut self) -> wgpu::WriteOnly<'_, [u8]> {
        self.slice(..)
    }
}

impl BufferView for wgpu::QueueWriteBufferView {
    fn write_only(&mut self) -> wgpu::WriteOnly<'_, [u8]> {
        self.slice(..)
    }
}

/// Buffer views of the headers, the points and, where the count is to load
/// them, the bounds.
impl<B: BufferView> PartViews for (B, B, Option<B>) {
    fn views(&mut self) -> Views<'_> {
        (
            self.0.write_only(),
            self.1.write_only(),
            self.2.as_mut().map(|b| b.write_only()),
        )
    }
}

/// Views of the ranges `h` of `headers`, `p` of `points` and, if given, `b` of
/// `bounds`, all mapped for writing.
pub(crate) fn mapped_views(
    (headers, h): (&wgpu::Buffer, Range<u64>),
    (points, p): (&wgpu::Buffer, Range<u64>),
    bounds: Option<(&wgpu::Buffer, Range<u64>)>,
) -> Result<(
    wgpu::BufferViewMut,
    wgpu::BufferViewMut,
    Option<wgpu::BufferViewMut>,
)> {
    let view = |b: &wgpu::Buffer, r| {
        b.get_mapped_range_mut(r)
            .map_err(|e| Error::Gpu(format!("mapped range: {e}")))
    };
    let bounds = match bounds {
        Some((b, r)) => Some(view(b, r)?),
        None => None,
    };
    Ok((view(headers, h)?, view(points, p)?, bounds))
}

/// Host memory (no bounds).
impl PartViews for (&mut [u8], &mut [u8]) {
    fn views(&mut self) -> Views<'_> {
        ((&mut *self.0).into(), (&mut *self.1).into(), None)
    }
}

/// Packs `plan.range` of `segments`: a header each ([`GpuSegment`], or in a
/// planar plan [`GpuPlanarSegment`]) into the headers, their control points into
/// the points (room for `plan.points`) and, where the views have them, their
/// bounds ([`stored_bound`], 16 bytes each). Each of the plan's parts (one per
/// core for large ranges) is packed by its own thread, straight into the views
/// that `views(header bytes, point bytes, bound bytes)` gives for it (asked for
/// in order: the ranges are contiguous, from 0). `index_base + i` names segment
/// `range.start + i` in errors; on invalid segments the error is the first in
/// batch order. Returns what the range holds (its degrees, and whether it is
/// packed planar: [`Contents`]), or that the plan was given up ([`Again`]: a
/// strided plan met a segment of more points than its room, or a planar plan a z
/// that is not +0).
pub(crate) fn pack_into<S: PackSource + ?Sized, V: PartViews>(
    segments: &S,
    plan: &PackPlan,
    index_base: usize,
    mut views: impl FnMut(Range<u64>, Range<u64>, Range<u64>) -> Result<V>,
) -> Result<Packing> {
    let base = plan.range.start;
    let name = move |i: usize| index_base + (i - base);
    let header = plan.header_bytes();
    let point = plan.point_bytes();
    let mut parts = Vec::with_capacity(plan.parts.len());
    for (k, (r, first)) in plan.parts.iter().enumerate() {
        if r.is_empty() {
            continue;
        }
        let end = plan.parts.get(k + 1).map_or(plan.points, |(_, next)| *next);
        let h = (r.start - base) as u64 * header..(r.end - base) as u64 * header;
        let p = *first as u64 * point..end as u64 * point;
        let b = (r.start - base) as u64 * 16..(r.end - base) as u64 * 16;
        parts.push((r.clone(), *first, views(h, p, b)?));
    }
    // Raised by the part that meets a segment the plan has no room for (WIDER,
    // OFF_PLANE): the others stop.
    let stop = std::sync::atomic::AtomicU8::new(0);
    let part_plan = PartPlan {
        stride: plan.stride,
        planar: plan.planar,
        stop: &stop,
    };
    let done = run_parallel(parts, |(r, first, mut v)| {
        let packed = segments.pack_part(r, first, &part_plan, &name, v.views());
        (packed, v)
    });
    // The parts are in batch order, and each stops at its first error (or at a
    // segment the plan has no room for): the first part that stopped decides.
    // The views are dropped here, on the calling thread: a staging view's drop
    // submits its write, whose errors the caller's error scopes (this thread's)
    // catch.
    let mut packed = Ok(Some(Shape::default()));
    for (result, views) in done {
        drop(views);
        if let Ok(Some(shape)) = packed {
            packed = result.map(|r| r.map(|part| shape.and(part)));
        }
    }
    let flags = stop.into_inner();
    packed.map(|r| match r {
        Some(s) => Packing::Done(Contents {
            degrees: Degrees::of_points(s.least, s.most),
            // (A planar plan gave up at any z off the plane; a wide one may hold
            // only +0 too, but is read as wide.)
            planar: plan.planar,
        }),
        None => Packing::Again(Again {
            wider: flags & WIDER != 0,
            off_plane: flags & OFF_PLANE != 0,
        }),
    })
}

/// What every part of a plan packs by: the room a strided plan gives each
/// segment, the layout, and the flags the parts stop at.
pub(crate) struct PartPlan<'a> {
    stride: Option<usize>,
    planar: bool,
    stop: &'a std::sync::atomic::AtomicU8,
}

impl PartPlan<'_> {
    /// Whether a part stops before its next segment, of `k` points (`off_plane`:
    /// with a z that is not +0): raising the flag where the plan has no room for
    /// it, or because another part raised one.
    fn stops(&self, k: usize, off_plane: bool) -> bool {
        use std::sync::atomic::Ordering::Relaxed;
        let flag = if self.planar && off_plane {
            OFF_PLANE
        } else if self.stride.is_some_and(|room| k > room) {
            WIDER
        } else {
            0
        };
        if flag != 0 {
            self.stop.fetch_or(flag, Relaxed);
            return true;
        }
        self.stop.load(Relaxed) != 0
    }
}

/// What [`pack_part`] found of the segments it packed: the fewest and the most
/// points of one (`usize::MAX` and 0 for none).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shape {
    least: usize,
    most: usize,
}

impl Default for Shape {
    fn default() -> Self {
        Shape {
            least: usize::MAX,
            most: 0,
        }
    }
}

impl Shape {
    /// The shape of two parts together.
    fn and(self, other: Shape) -> Shape {
        Shape {
            least: self.least.min(other.least),
            most: self.most.max(other.most),
        }
    }

    /// Adds a segment of `k` points.
    fn add(&mut self, k: usize) {
        self.least = self.least.min(k);
        self.most = self.most.max(k);
    }
}

/// Whether every z of a prepared segment of `k` points is +0, by its bits: a -0
/// written as the first or last vertex must stay -0, which a planar emit
/// (writing z as +0) would not keep.
fn in_plane(p: &budget::Prepared, k: usize) -> bool {
    let zero = |z: f32| z.to_bits() == 0;
    zero(p.origin[2])
        && zero(p.start[2])
        && zero(p.end[2])
        && p.points[..k].iter().all(|q| zero(q[2]))
}

/// Packs the segments `range`, whose first point is `first` of the packed range,
/// into views that start at that segment and that point: each header (`H`
/// bytes) and point (`P` bytes: 48 and 16, or planar 32 and 8) written where it
/// goes, as it is made (and each bound, where there is a view for them, a block
/// at a time: [`BoundBlock`]), by the plan's room and layout. Returns their
/// [`Shape`], or `None` at the first segment the plan has no room for (more
/// points than a strided plan's room, a z that is not +0 in a planar plan:
/// raising the flag), or once another part raised one.
fn pack_part<S: PackSource + ?Sized, const H: usize, const P: usize>(
    segments: &S,
    range: Range<usize>,
    first: usize,
    plan: &PartPlan<'_>,
    name: &(dyn Fn(usize) -> usize + Sync),
    (headers, points, bounds): Views<'_>,
) -> Result<Option<Shape>> {
    debug_assert_eq!(H as u64, header_bytes(plan.planar));
    debug_assert_eq!(P as u64, point_bytes(plan.planar));
    let mut headers = headers.into_chunks::<H>().0.into_iter();
    let mut points = points.into_chunks::<P>().0.into_iter();
    let mut bounds = bounds.map(|b| b.into_chunks::<16>().0.into_iter());
    let mut next = first;
    let mut shape = Shape::default();
    let mut block = BoundBlock::new();
    for i in range {
        // A cubic in the plane z = +0 (2D input), where the plan is planar: the
        // same bytes as below, from its x and y alone.
        if plan.planar {
            if let Some(c) = segments.planar_cubic(i) {
                shape.add(4);
                if plan.stops(4, false) {
                    return Ok(None);
                }
                let room = plan.stride.unwrap_or(point_room(4, true));
                for k in 0..room {
                    let point = points.next().expect("the plan's points");
                    point.write(pod_bytes(c.points.get(k).copied().unwrap_or_default()));
                }
                let header = headers.next().expect("the plan's segments");
                header.write(pod_bytes(GpuPlanarSegment {
                    origin: c.origin,
                    start: c.start,
                    end: c.end,
                    first_point: next as u32,
                    info: 3,
                }));
                if let Some(bounds) = bounds.as_mut() {
                    if block.push_planar(&c) {
                        write_bounds(block.finish(), bounds);
                    }
                }
                next += room;
                continue;
            }
        }
        let p = segments.prepare(i).map_err(|e| Error::Segment {
            segment: name(i),
            source: Box::new(e),
        })?;
        let k = p.degree + 1;
        shape.add(k);
        if plan.stops(k, plan.planar && !in_plane(&p, k)) {
            return Ok(None);
        }
        // The slots past the degree are written too (`Prepared` zeroes them).
        let room = plan.stride.unwrap_or(point_room(k, plan.planar));
        for q in &p.points[..room] {
            let point = points.next().expect("the plan's points");
            point.write(if plan.planar {
                pod_bytes([q[0], q[1]])
            } else {
                pod_bytes([q[0], q[1], q[2], 0.0f32])
            });
        }
        let header = headers.next().expect("the plan's segments");
        header.write(if plan.planar {
            pod_bytes(GpuPlanarSegment {
                origin: [p.origin[0], p.origin[1]],
                start: [p.start[0], p.start[1]],
                end: [p.end[0], p.end[1]],
                first_point: next as u32,
                info: p.degree as u32,
            })
        } else {
            pod_bytes(GpuSegment {
                origin: p.origin,
                first_point: next as u32,
                start: p.start,
                info: p.degree as u32,
                end: p.end,
                _pad: 0,
            })
        });
        if let Some(bounds) = bounds.as_mut() {
            if block.push(&p) {
                write_bounds(block.finish(), bounds);
            }
        }
        next += room;
    }
    if let Some(bounds) = bounds.as_mut() {
        write_bounds(block.finish(), bounds);
    }
    Ok(Some(shape))
}

/// Writes the bounds of a finished block into the next of `views`.
fn write_bounds<'a>(
    finished: &[[u32; 4]],
    views: &mut impl Iterator<Item = wgpu::WriteOnly<'a, [u8; 16]>>,
) {
    for bound in finished {
        let view = views.next().expect("the plan's segments");
        view.write(bytemuck::cast(*bound));
    }
}

/// `value`'s bytes as an array of `N` (its size: checked where monomorphized).
fn pod_bytes<T: Pod, const N: usize>(value: T) -> [u8; N] {
    let mut bytes = [0u8; N];
    bytes.copy_from_slice(bytemuck::bytes_of(&value));
    bytes
}

/// Segments whose bounds [`pack_part`] computes together.
const BOUND_BLOCK: usize = 16;

/// The bounds of a block of consecutive segments ([`stored_bound`]'s values):
/// cubics in the plane z = 0 (the common case) side by side, in short loops of
/// independent lanes that the compiler vectorizes (one at a time, each bound's
/// chain of dependent operations and square roots was waited on: half the
/// packing's time again); the others one by one.
struct BoundBlock {
    len: usize,
    /// The planar cubics' x and y, point by point, lane by lane.
    x: [[f32; BOUND_BLOCK]; 4],
    y: [[f32; BOUND_BLOCK]; 4],
    /// Their origins' norms (in f64).
    origin: [f64; BOUND_BLOCK],
    planar: [bool; BOUND_BLOCK],
    out: [[u32; 4]; BOUND_BLOCK],
}

impl BoundBlock {
    fn new() -> Self {
        BoundBlock {
            len: 0,
            x: [[0.0; BOUND_BLOCK]; 4],
            y: [[0.0; BOUND_BLOCK]; 4],
            origin: [0.0; BOUND_BLOCK],
            planar: [false; BOUND_BLOCK],
            out: [[0; 4]; BOUND_BLOCK],
        }
    }

    /// Adds the next segment; whether the block is then full.
    #[inline]
    fn push(&mut self, p: &budget::Prepared) -> bool {
        let j = self.len;
        let planar = p.degree == 3 && p.points[..4].iter().all(|q| q[2] == 0.0);
        self.planar[j] = planar;
        if planar {
            for (i, q) in p.points[..4].iter().enumerate() {
                self.x[i][j] = q[0];
                self.y[i][j] = q[1];
            }
            self.origin[j] = origin_norm(p.origin);
        } else {
            self.out[j] = stored_bound(p);
        }
        self.len += 1;
        self.len == BOUND_BLOCK
    }

    /// Adds the next segment, a cubic in the plane z = +0 ([`BoundBlock::push`]
    /// of its [`budget::Prepared`]); whether the block is then full.
    #[inline(always)]
    fn push_planar(&mut self, c: &budget::PlanarCubic) -> bool {
        let j = self.len;
        self.planar[j] = true;
        for (i, q) in c.points.iter().enumerate() {
            self.x[i][j] = q[0];
            self.y[i][j] = q[1];
        }
        self.origin[j] = origin_norm([c.origin[0], c.origin[1], 0.0]);
        self.len += 1;
        self.len == BOUND_BLOCK
    }

    /// The block's bounds, in order; the block is then empty.
    fn finish(&mut self) -> &[[u32; 4]] {
        let max = |a: f64, b: f64| if a > b { a } else { b };
        let max32 = |a: f32, b: f32| if a > b { a } else { b };
        let (mut r2, mut d2, mut m) = (
            [0.0f64; BOUND_BLOCK],
            [0.0f64; BOUND_BLOCK],
            [0.0f32; BOUND_BLOCK],
        );
        for j in 0..BOUND_BLOCK {
            // (Locals, not arrays mapped by closures: those were not inlined.)
            let (x0, x1, x2, x3) = (self.x[0][j], self.x[1][j], self.x[2][j], self.x[3][j]);
            let (y0, y1, y2, y3) = (self.y[0][j], self.y[1][j], self.y[2][j], self.y[3][j]);
            let (a0, a1, a2, a3) = (
                max32(x0.abs(), y0.abs()),
                max32(x1.abs(), y1.abs()),
                max32(x2.abs(), y2.abs()),
                max32(x3.abs(), y3.abs()),
            );
            m[j] = max32(max32(max32(0.0, a0), a1), max32(a2, a3));
            let (x0, x1, x2, x3) = (f64::from(x0), f64::from(x1), f64::from(x2), f64::from(x3));
            let (y0, y1, y2, y3) = (f64::from(y0), f64::from(y1), f64::from(y2), f64::from(y3));
            let (s0, s1, s2, s3) = (
                x0 * x0 + y0 * y0,
                x1 * x1 + y1 * y1,
                x2 * x2 + y2 * y2,
                x3 * x3 + y3 * y3,
            );
            r2[j] = max(max(max(0.0, s0), s1), max(s2, s3));
            let (dx0, dy0) = (x0 - 2.0 * x1 + x2, y0 - 2.0 * y1 + y2);
            let (dx1, dy1) = (x1 - 2.0 * x2 + x3, y1 - 2.0 * y2 + y3);
            d2[j] = max(max(0.0, dx0 * dx0 + dy0 * dy0), dx1 * dx1 + dy1 * dy1);
        }
        for j in 0..BOUND_BLOCK {
            if self.planar[j] {
                self.out[j] = bound_from(3, m[j], r2[j], d2[j], self.origin[j]);
            }
        }
        let len = std::mem::take(&mut self.len);
        &self.out[..len]
    }
}

/// The tolerance-independent part of a segment's count, packed with the segment
/// for the count pass to load (`bounds` in shaders/count.wgsl, its `BOUNDS` 1)
/// instead of computing it from the points: the scale exponent `e` (+ 1024) and
/// the degree (<< 16), then as f32 bits the bound on max|Q''| in units of `2^e`,
/// `R` in units of `2^e` and the origin's rounding term. The shader's formulas, from the same f32 points, in
/// f64 and rounded to f32 once each: within the f32 rounding of what the shader
/// computes, and as far inside the margins they carry (2^-10 against the
/// rounding's 2^-24), so the same guarantee.
pub(crate) fn stored_bound(p: &budget::Prepared) -> [u32; 4] {
    // Each degree's points as an array: loops of known length, unrolled. Cubics
    // in the plane z = 0 (the common case), x and y alone: their z terms are
    // zeros, which add nothing to a sum of squares or a maximum of magnitudes.
    match p.degree {
        3 if p.points[..4].iter().all(|q| q[2] == 0.0) => bound_of::<4, 2>(p),
        1 => bound_of::<2, 3>(p),
        2 => bound_of::<3, 3>(p),
        3 => bound_of::<4, 3>(p),
        4 => bound_of::<5, 3>(p),
        5 => bound_of::<6, 3>(p),
        6 => bound_of::<7, 3>(p),
        _ => bound_of::<8, 3>(p),
    }
}

/// [`stored_bound`] for `N` control points. Short dependency chains (this runs
/// inside the packing loop, where the processor overlaps segments): `R²` and
/// `D²` in f64 from the unscaled points (exact squares and sums of f32 values
/// within f64's range), scaled by `2^-e` after their roots (a power of two: the
/// same roots as of the scaled points), beside the exponent's maximum, taken as
/// a tree.
#[inline(always)]
fn bound_of<const N: usize, const D: usize>(p: &budget::Prepared) -> [u32; 4] {
    let n = N - 1;
    // (Maxima without f32::max's and f64::max's NaN cases: the prepared points
    // are finite.)
    let max = |a: f64, b: f64| if a > b { a } else { b };
    let max32 = |a: f32, b: f32| if a > b { a } else { b };
    let largest: [f32; N] =
        std::array::from_fn(|i| p.points[i][..D].iter().fold(0.0, |m, c| max32(m, c.abs())));
    let q: [[f64; D]; N] =
        std::array::from_fn(|i| std::array::from_fn(|k| f64::from(p.points[i][k])));
    let squared = |v: [f64; D]| v.iter().fold(0.0, |s, c| s + c * c);
    let r2 = q.map(squared).into_iter().fold(0.0, max);
    let mut d2 = 0.0f64;
    for i in 2..N {
        let (a, b, c) = (q[i - 2], q[i - 1], q[i]);
        d2 = max(
            d2,
            squared(std::array::from_fn(|k| a[k] - 2.0 * b[k] + c[k])),
        );
    }
    let m = largest.into_iter().fold(0.0f32, max32);
    bound_from(n, m, r2, d2, origin_norm(p.origin))
}

/// `|origin|`, in f64.
#[inline(always)]
fn origin_norm(origin: [f32; 3]) -> f64 {
    let [x, y, z] = origin.map(f64::from);
    (x * x + y * y + z * z).sqrt()
}

/// The stored bound of a segment of degree `n` whose largest relative
/// coordinate is `m`, largest squared `|Pi − origin|` `r2` and largest squared
/// second difference `d2` (unscaled), and whose origin is `origin` from 0.
#[inline(always)]
fn bound_from(n: usize, m: f32, r2: f64, d2: f64, origin: f64) -> [u32; 4] {
    // The exponent as the shader's `exponent_of` finds it, from the f32 largest
    // relative coordinate (subnormals count as 2^-126); 2^-e is within f64's
    // normal range (e from -125 to 128).
    let e = if m > 0.0 {
        (((m.to_bits() >> 23) & 0xff) as i32).max(1) - 126
    } else {
        0
    };
    let scale = f64::from_bits(((1023 - e) as u64) << 52);
    let (r, d) = (r2.sqrt() * scale, d2.sqrt() * scale);
    let u = budget::UNIT_ROUNDOFF;
    let m2 = (n * n.saturating_sub(1)) as f64 * (d * budget::MARGIN + 16.0 * u * r);
    let origin_term = 2.0 * origin * u * budget::MARGIN;
    [
        (e + 1024) as u32 | (n as u32) << 16,
        (m2 as f32).to_bits(),
        (r as f32).to_bits(),
        (origin_term as f32).to_bits(),
    ]
}

/// How many control points a segment takes in the points array.
pub fn packed_points(segment: &Segment) -> usize {
    match segment {
        Segment::Bezier(b) => b.degree().min(MAX_DEGREE) + 1,
        Segment::Hermite(_) => 4,
    }
}

/// A subdivision mode's number in the shaders (`Params::mode`, the count's
/// `MODE`).
pub fn mode(subdivision: Subdivision) -> u32 {
    match subdivision {
        Subdivision::Pow2 => 0,
        Subdivision::Exact => 1,
        Subdivision::Adaptive => 2,
    }
}

/// The uniform parameters of one chunk.
pub fn params(options: &TessellationOptions, segment_count: u32, vertex_base: u32) -> GpuParams {
    GpuParams {
        segment_count,
        vertex_base,
        mode: mode(options.subdivision),
        max_level: options.max_level,
        tolerance: budget::tolerance_f32(options.tolerance),
        vertex_total: 0,
        segment_start: 0,
        vertex_start: 0,
        vertex_capacity: 0,
        speculative: 0,
        bounds: 0,
        placement_base: 0,
        point_count: 0,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::tessellate::gpu::shaders;

    fn module(source: &str) -> naga::Module {
        naga::front::wgsl::parse_str(source)
            .unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)))
    }

    #[test]
    fn every_shader_parses_and_validates() {
        for (name, source) in shaders::all() {
            let source = source.as_str();
            let m = module(source);
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            )
            .validate(&m)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
        }
    }

    /// Offset of every member of the WGSL struct `name`, by naga's layouter, with
    /// the struct's size.
    pub(crate) fn wgsl_layout(source: &str, name: &str) -> (Vec<(String, u32)>, u32) {
        let m = module(source);
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(m.to_ctx()).unwrap();
        let (handle, ty) = m
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no struct {name}"));
        let naga::TypeInner::Struct { members, .. } = &ty.inner else {
            panic!("{name} is not a struct");
        };
        let offsets = members
            .iter()
            .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
            .collect();
        (offsets, layouter[handle].size)
    }

    /// Asserts that the WGSL struct has exactly these members at these offsets and
    /// the Rust struct's size.
    fn assert_layout(source: &str, name: &str, rust_size: usize, rust: &[(&str, usize)]) {
        let (members, size) = wgsl_layout(source, name);
        assert_eq!(size as usize, rust_size, "{name}: size");
        let want: Vec<(String, u32)> = rust
            .iter()
            .map(|(n, o)| (n.to_string(), *o as u32))
            .collect();
        assert_eq!(members, want, "{name}: members and offsets");
    }

    #[test]
    fn a_batch_of_cubics_alone_takes_the_cubic_emit() {
        use shaders::Degrees;
        assert_eq!(Degrees::of_points(4, 4), Degrees::Cubic);
        // A line or a quadratic among the cubics.
        assert_eq!(Degrees::of_points(2, 4), Degrees::Low);
        assert_eq!(Degrees::of_points(3, 4), Degrees::Low);
        assert_eq!(Degrees::of_points(2, 3), Degrees::Low);
        assert_eq!(Degrees::of_points(4, 5), Degrees::Any);
        assert_eq!(Degrees::of_points(4, 8), Degrees::Any);
        // An empty range.
        assert_eq!(Degrees::of_points(usize::MAX, 0), Degrees::Low);
    }

    #[test]
    fn rust_structs_match_wgsl_layout_field_by_field() {
        use std::mem::{offset_of, size_of};
        assert_layout(
            shaders::COUNT,
            "Segment",
            size_of::<GpuSegment>(),
            &[
                ("origin", offset_of!(GpuSegment, origin)),
                ("first_point", offset_of!(GpuSegment, first_point)),
                ("start", offset_of!(GpuSegment, start)),
                ("info", offset_of!(GpuSegment, info)),
                ("end", offset_of!(GpuSegment, end)),
                ("_pad", offset_of!(GpuSegment, _pad)),
            ],
        );
        assert_layout(
            shaders::COUNT,
            "Params",
            size_of::<GpuParams>(),
            &[
                ("segment_count", offset_of!(GpuParams, segment_count)),
                ("vertex_base", offset_of!(GpuParams, vertex_base)),
                ("mode", offset_of!(GpuParams, mode)),
                ("max_level", offset_of!(GpuParams, max_level)),
                ("tolerance", offset_of!(GpuParams, tolerance)),
                ("vertex_total", offset_of!(GpuParams, vertex_total)),
                ("segment_start", offset_of!(GpuParams, segment_start)),
                ("vertex_start", offset_of!(GpuParams, vertex_start)),
                ("vertex_capacity", offset_of!(GpuParams, vertex_capacity)),
                ("speculative", offset_of!(GpuParams, speculative)),
                ("bounds", offset_of!(GpuParams, bounds)),
                ("placement_base", offset_of!(GpuParams, placement_base)),
                ("point_count", offset_of!(GpuParams, point_count)),
            ],
        );
        assert_layout(
            &shaders::emit(VertexLayout::Vec4, true, shaders::Contents::ANY),
            "Range",
            size_of::<GpuRange>(),
            &[
                ("first", offset_of!(GpuRange, first)),
                ("count", offset_of!(GpuRange, count)),
                ("level", offset_of!(GpuRange, level)),
                ("_pad", offset_of!(GpuRange, _pad)),
            ],
        );
        assert_layout(
            shaders::COUNT,
            "Status",
            size_of::<GpuStatus>(),
            &[
                ("total", offset_of!(GpuStatus, total)),
                ("first_exceeding", offset_of!(GpuStatus, first_exceeding)),
                ("first_too_fine", offset_of!(GpuStatus, first_too_fine)),
                ("max_count", offset_of!(GpuStatus, max_count)),
            ],
        );
        assert_layout(
            shaders::SCAN,
            "ScanParams",
            size_of::<ScanParams>(),
            &[
                ("n", offset_of!(ScanParams, n)),
                ("track_max", offset_of!(ScanParams, track_max)),
                ("_pad1", offset_of!(ScanParams, _pad1)),
                ("_pad2", offset_of!(ScanParams, _pad2)),
            ],
        );
    }

    /// The bounds packed for the count are the CPU count's own (`budget::bound`,
    /// which the count mirrors): the same exponent, the bound on max|Q''|
    /// rounded to f32, and the origin's term; the planar cubics' block gives the
    /// one-by-one values bit for bit. Random segments of every degree, 2D (z = 0
    /// and −0) and 3D, Hermite, and magnitudes from 1e-42 (relative coordinates
    /// below f32's normal range: there the exponent is the shader's, at least
    /// -125, and the bound the same in absolute units) to 5e37.
    #[test]
    fn packed_bounds_are_the_counts() {
        use crate::tessellate::budget;
        use crate::{Bezier, Hermite, Subdivision};
        use glam::DVec3;
        let mut unit = crate::tessellate::unit_numbers(11);
        let mut block = BoundBlock::new();
        let mut expected = Vec::new();
        let (mut checked, mut subnormal) = (0, 0);
        for k in 0..2_000 {
            let scale = match k % 50 {
                0 => 1e-42,
                1 => 5e37,
                _ => 10f64.powi((unit() * 60.0) as i32 - 30),
            };
            let planar = k % 3 != 0;
            let mut point = || {
                let p = DVec3::new(unit() - 0.5, unit() - 0.5, 0.0) * scale;
                match (planar, k % 2) {
                    (true, 0) => p,
                    (true, _) => DVec3::new(p.x, p.y, -0.0),
                    (false, _) => p + DVec3::new(3.0, -1.0, unit() - 0.5) * scale,
                }
            };
            let segment: Segment = if k % 7 == 0 {
                Hermite::new(point(), point(), point(), point()).into()
            } else {
                let degree = if k % 2 == 0 { 3 } else { 1 + k % 7 };
                Bezier::new((0..=degree).map(|_| point()).collect())
                    .unwrap()
                    .into()
            };
            let p = budget::prepare(&segment).unwrap();
            let stored = stored_bound(&p);
            let cpu = budget::bound(&p, Subdivision::Pow2);
            let e = (stored[0] & 0xffff) as i32 - 1024;
            assert_eq!(stored[0] >> 16, p.degree as u32);
            let largest = p
                .points
                .iter()
                .flatten()
                .fold(0.0f32, |m, c| m.max(c.abs()));
            if largest >= f32::MIN_POSITIVE {
                assert_eq!(e, cpu.exponent, "{segment:?}");
                assert_eq!(
                    f32::from_bits(stored[1]),
                    cpu.second_derivative as f32,
                    "{segment:?}"
                );
            } else {
                // In the shader's units (2^e, e ≥ -125): the same bound, rounded.
                assert_eq!(e, if largest > 0.0 { -125 } else { 0 }, "{segment:?}");
                let absolute = cpu.second_derivative * budget::pow2(cpu.exponent);
                let m2 = f64::from(f32::from_bits(stored[1])) * budget::pow2(e);
                assert!((m2 - absolute).abs() <= absolute * 1e-7, "{segment:?}");
            }
            subnormal += usize::from(largest < f32::MIN_POSITIVE);
            let origin = DVec3::from_array(p.origin.map(f64::from)).length();
            let term = 2.0 * budget::UNIT_ROUNDOFF * origin * budget::MARGIN;
            assert_eq!(f32::from_bits(stored[3]), term as f32);
            // R: what the error bound takes it for, the largest |Pi − origin|.
            let r = p.points[..=p.degree]
                .iter()
                .map(|q| DVec3::from_array(q.map(f64::from)).length())
                .fold(0.0, f64::max);
            let r = r * budget::pow2(-e);
            assert_eq!(f32::from_bits(stored[2]), r as f32, "{segment:?}");
            expected.push(stored);
            if block.push(&p) {
                assert_eq!(block.finish(), &expected[..]);
                checked += expected.len();
                expected.clear();
            }
        }
        assert_eq!(block.finish(), &expected[..]);
        assert!(checked > 1_900 && subnormal > 10, "{checked} {subnormal}");
    }

    #[test]
    fn packing_is_relative_to_the_box_centre() {
        use crate::{Bezier, Hermite};
        use glam::DVec3;
        let b = Bezier::from_2d(&[[1e5, 1e5], [1e5 + 0.5, 1e5 + 0.25]]).unwrap();
        let h = Hermite::new(
            DVec3::splat(3.0),
            DVec3::splat(4.0),
            DVec3::X * 3.0,
            DVec3::Y * 3.0,
        );
        let mut p = Packed::default();
        pack(&[b.into(), h.into()], 0, &mut p).unwrap();
        assert_eq!(p.segments[0].origin, [1e5 + 0.25, 1e5 + 0.125, 0.0]);
        assert_eq!(p.segments[0].start, [1e5, 1e5, 0.0]);
        assert_eq!(p.segments[0].end, [1e5 + 0.5, 1e5 + 0.25, 0.0]);
        assert_eq!(p.points[1], [0.25, 0.125, 0.0, 0.0]);
        // Hermite as its cubic Bézier form (3,3,3), (4,3,3), (4,3,4)... relative.
        assert_eq!(p.segments[1].info, 3);
        assert_eq!(p.segments[1].first_point, 2);
        assert_eq!(p.segments[1].start, [3.0, 3.0, 3.0]);
        assert_eq!(p.segments[1].end, [4.0, 4.0, 4.0]);
        assert_eq!(p.points.len(), 6);
        let huge = Bezier::from_2d(&[[0.0, 0.0], [1e300, 0.0]]).unwrap();
        assert!(matches!(
            pack(&[huge.into()], 7, &mut p),
            Err(Error::Segment { segment: 7, .. })
        ));
    }

    #[test]
    fn parallel_packing_matches_and_reports_the_first_error() {
        use crate::Bezier;
        use glam::DVec3;
        // Mixed degrees, so that the parts' point offsets differ from their segment
        // offsets; enough segments for several threads.
        let mut segments: Vec<Segment> = (0..100_000)
            .map(|i| {
                let n = 1 + i % 7;
                let pts = (0..=n)
                    .map(|k| DVec3::new(i as f64, k as f64, 0.5))
                    .collect();
                Bezier::new(pts).unwrap().into()
            })
            .collect();
        let mut p = Packed::default();
        pack(&segments, 0, &mut p).unwrap();
        let mut next = 0u32;
        for (i, (s, h)) in segments.iter().zip(&p.segments).enumerate() {
            assert_eq!(h.first_point, next, "segment {i}");
            let n = s.degree() as f32;
            assert_eq!(h.origin, [i as f32, n / 2.0, 0.5]);
            assert_eq!(p.points[next as usize], [0.0, -n / 2.0, 0.0, 0.0]);
            next += s.degree() as u32 + 1;
        }
        assert_eq!(p.points.len(), next as usize);
        let far = || -> Segment { Bezier::from_2d(&[[0.0, 0.0], [1e300, 0.0]]).unwrap().into() };
        segments[90_000] = far();
        segments[70_000] = far();
        assert!(matches!(
            pack(&segments, 5, &mut p),
            Err(Error::Segment {
                segment: 70_005,
                ..
            })
        ));
        // And across the parts (threads): an error in an earlier part comes first.
        segments[20_000] = far();
        assert!(matches!(
            pack(&segments, 5, &mut p),
            Err(Error::Segment {
                segment: 20_005,
                ..
            })
        ));
    }

    /// A source that packs every segment by [`PackSource::prepare`]: no planar
    /// cubic taken apart.
    struct General<'a, S>(&'a S);

    impl<S: PackSource> PackSource for General<'_, S> {
        fn len(&self) -> usize {
            self.0.len()
        }
        fn points_of(&self, i: usize) -> usize {
            self.0.points_of(i)
        }
        fn prepare(&self, i: usize) -> Result<budget::Prepared> {
            self.0.prepare(i)
        }
        fn segment(&self, i: usize) -> Result<Segment> {
            self.0.segment(i)
        }
    }

    /// Packs `plan` of `s` into host memory with the bounds: what [`pack_into`]
    /// returned, the headers', the points' and the bounds' bytes.
    fn pack_with_bounds<S: PackSource>(s: &S, plan: &PackPlan) -> (Result<Packing>, [Vec<u8>; 3]) {
        let mut headers = vec![0u8; s.len() * plan.header_bytes() as usize];
        let mut points = vec![0u8; plan.points * plan.point_bytes() as usize];
        let mut bounds = vec![0u8; s.len() * 16];
        let packed = {
            let (mut h, mut p, mut b) = (&mut headers[..], &mut points[..], &mut bounds[..]);
            pack_into(s, plan, 0, |hr, pr, br| {
                Ok(Triple(take(&mut h, hr), take(&mut p, pr), take(&mut b, br)))
            })
        };
        (packed, [headers, points, bounds])
    }

    /// The first `r.end - r.start` bytes of `rest`, which keeps the others.
    fn take<'a>(rest: &mut &'a mut [u8], r: Range<u64>) -> &'a mut [u8] {
        let (part, tail) = std::mem::take(rest).split_at_mut((r.end - r.start) as usize);
        *rest = tail;
        part
    }

    struct Triple<'a>(&'a mut [u8], &'a mut [u8], &'a mut [u8]);

    impl PartViews for Triple<'_> {
        fn views(&mut self) -> Views<'_> {
            (
                (&mut *self.0).into(),
                (&mut *self.1).into(),
                Some((&mut *self.2).into()),
            )
        }
    }

    /// The planar cubics taken apart (`budget::prepare_planar_cubic`,
    /// `BoundBlock::push_planar`) pack the same bytes, headers, points and
    /// bounds, as the general path, in both plans, over more than one part and
    /// with other segments among them: ±0 in x and y, -0 and other z (not taken
    /// apart), magnitudes from f64's subnormals and f32's to a quarter of the
    /// largest allowed, other degrees and Hermites.
    #[test]
    fn planar_cubics_taken_apart_pack_what_the_general_path_packs() {
        use crate::{Bezier, Hermite};
        use glam::DVec3;
        let mut unit = crate::tessellate::unit_numbers(23);
        let mut planar_z = 0;
        let segments: Vec<Segment> = (0..70_000)
            .map(|k| {
                let scale = match k % 40 {
                    0 => 1e-42,
                    1 => budget::MAX_COORDINATE / 4.0,
                    2 => 0.0,
                    // (f64's subnormals.)
                    3 => 1e-310,
                    _ => 10f64.powi((unit() * 40.0) as i32 - 20),
                };
                let z = match k % 97 {
                    0 => -0.0,
                    1 => 1.0,
                    _ => 0.0,
                };
                let centre = [unit() - 0.5, unit() - 0.5].map(|c| c * scale * 4.0);
                let mut point = |i: usize| {
                    let c = |v: f64| match (k + i) % 29 {
                        0 => 0.0,
                        1 => -0.0,
                        _ => v,
                    };
                    DVec3::new(
                        c(centre[0] + (unit() - 0.5) * scale),
                        c(centre[1] + (unit() - 0.5) * scale),
                        if i == 2 { z } else { 0.0 },
                    )
                };
                match k % 31 {
                    0 => Hermite::new(point(0), point(1), point(2), point(3)).into(),
                    1 => Bezier::new((0..3).map(&mut point).collect())
                        .unwrap()
                        .into(),
                    _ => {
                        let s: Segment = Bezier::new((0..4).map(&mut point).collect())
                            .unwrap()
                            .into();
                        planar_z += usize::from(budget::prepare_planar_cubic(&s).is_some());
                        s
                    }
                }
            })
            .collect();
        assert!(planar_z > 60_000, "{planar_z}");
        // Beyond the largest coordinate: prepare's, for its error.
        for far in [budget::MAX_COORDINATE * 1.01, -1e300] {
            let s: Segment = Bezier::from_2d(&[[0.0, 0.0], [1.0, 0.0], [1.0, far], [0.0, 1.0]])
                .unwrap()
                .into();
            assert!(budget::prepare(&s).is_err());
            assert_eq!(budget::prepare_planar_cubic(&s), None, "{far}");
        }
        // Each taken apart is prepare's x and y, its z +0.
        for s in &segments {
            if let Some(c) = budget::prepare_planar_cubic(s) {
                let p = budget::prepare(s).unwrap();
                let xy = |v: [f32; 3]| {
                    assert_eq!(v[2].to_bits(), 0, "{s:?}");
                    [v[0].to_bits(), v[1].to_bits()]
                };
                let bits = |v: [f32; 2]| v.map(f32::to_bits);
                assert_eq!(p.degree, 3);
                assert_eq!(xy(p.origin), bits(c.origin), "{s:?}");
                assert_eq!(xy(p.start), bits(c.start), "{s:?}");
                assert_eq!(xy(p.end), bits(c.end), "{s:?}");
                for (q, r) in p.points[..4].iter().zip(c.points) {
                    assert_eq!(xy(*q), bits(r), "{s:?}");
                }
            }
        }
        // The segments in the plane alone (the planar plan is given up at the
        // others), and all of them (wide), in both plans.
        let in_plane: Vec<Segment> = segments
            .iter()
            .filter(|s| {
                budget::prepare(s).is_ok_and(|p| {
                    p.points
                        .iter()
                        .chain([&p.origin, &p.start, &p.end])
                        .all(|q| q[2].to_bits() == 0)
                })
            })
            .cloned()
            .collect();
        assert!(in_plane.len() > 60_000 && in_plane.len() < segments.len());
        for (s, planar) in [(&in_plane, true), (&segments, false)] {
            let s = &s[..];
            for plan in [
                PackPlan::strided(0..s.len(), planar),
                PackPlan::new(&s, 0..s.len(), planar),
            ] {
                assert!(plan.parts.len() > 1 || crate::tessellate::cores() == 1);
                let (fast, fast_bytes) = pack_with_bounds(&s, &plan);
                let (general, general_bytes) = pack_with_bounds(&General(&s), &plan);
                let done = |p: Result<Packing>| match p.unwrap() {
                    Packing::Done(c) => c,
                    Packing::Again(a) => panic!("given up: {a:?}"),
                };
                assert_eq!(done(fast), done(general));
                for (a, b) in fast_bytes.iter().zip(&general_bytes) {
                    assert!(a == b, "planar {planar}, strided {}", plan.stride.is_some());
                }
            }
        }
    }

    /// The same for f32 input ([`BezierF32`]): 2D cubics, 3D ones in the plane
    /// z = +0 and 3D ones with some z -0 or off the plane; a coordinate beyond
    /// the largest allowed or not finite is `prepare`'s error, in both.
    #[test]
    fn f32_cubics_taken_apart_pack_what_the_general_path_packs() {
        let mut unit = crate::tessellate::unit_numbers(29);
        let mut coordinate = |k: usize| -> f32 {
            let scale = match k % 41 {
                0 => 1e-42,
                1 => 1e37,
                _ => 10f64.powi((unit() * 30.0) as i32 - 15),
            };
            match k % 53 {
                0 => 0.0,
                1 => -0.0,
                _ => ((unit() - 0.5) * scale) as f32,
            }
        };
        let flat: Vec<f32> = (0..8 * 70_000).map(&mut coordinate).collect();
        let deep: Vec<f32> = (0..12 * 70_000)
            .map(|k| match (k % 3, k % 101) {
                (2, 0) => -0.0,
                (2, 1) => 1.5,
                (2, _) => 0.0,
                _ => coordinate(k),
            })
            .collect();
        let in_plane: Vec<f32> = deep
            .iter()
            .enumerate()
            .map(|(k, &c)| if k % 3 == 2 { 0.0 } else { c })
            .collect();
        let mut checked = 0;
        for (points, dimension, in_the_plane) in
            [(&flat, 2, true), (&in_plane, 3, true), (&deep, 3, false)]
        {
            let s = BezierF32::new(points, dimension, 3).unwrap();
            for planar in [true, false] {
                for plan in [
                    PackPlan::strided(0..s.len(), planar),
                    PackPlan::new(&s, 0..s.len(), planar),
                ] {
                    let (fast, fast_bytes) = pack_with_bounds(&s, &plan);
                    let (general, general_bytes) = pack_with_bounds(&General(&s), &plan);
                    let given_up = |p: Result<Packing>| match p.unwrap() {
                        Packing::Done(c) => Some(c),
                        Packing::Again(_) => None,
                    };
                    let done = given_up(fast);
                    assert_eq!(done, given_up(general));
                    if done.is_some() {
                        assert!(fast_bytes == general_bytes, "{dimension}D, planar {planar}");
                        checked += 1;
                    }
                }
            }
            // A y, then a z, beyond range, then not finite: the same error (in
            // a planar plan where the segments before it are in the plane).
            for (bad, axis) in [f32::MAX, f32::INFINITY, f32::NAN]
                .into_iter()
                .flat_map(|bad| (1..dimension).map(move |axis| (bad, axis)))
            {
                let mut points = points.clone();
                points[dimension * 4 * 1000 + axis] = bad;
                let s = BezierF32::new(&points, dimension, 3).unwrap();
                let plan = PackPlan::strided(0..s.len(), in_the_plane);
                let error = |p: Result<Packing>| p.err().map(|e| e.to_string());
                let fast = error(pack_with_bounds(&s, &plan).0);
                assert!(
                    fast.as_deref().is_some_and(|e| e.contains("segment 1000")),
                    "{fast:?}"
                );
                assert_eq!(fast, error(pack_with_bounds(&General(&s), &plan).0));
            }
        }
        // Every plan but the planar ones of the z off the plane, given up.
        assert_eq!(checked, 10);
    }

    /// Packs `plan` of `s` into host memory: what [`pack_into`] returned, the
    /// headers' bytes and the points' bytes.
    fn pack_bytes(s: &[Segment], plan: &PackPlan) -> (Result<Packing>, Vec<u8>, Vec<u8>) {
        let mut headers = vec![0u8; s.len() * plan.header_bytes() as usize];
        let mut points = vec![0u8; plan.points * plan.point_bytes() as usize];
        let packed = {
            let (mut h, mut p) = (&mut headers[..], &mut points[..]);
            pack_into(&s, plan, 0, |hr, pr, _| {
                let (part, rest) =
                    std::mem::take(&mut h).split_at_mut((hr.end - hr.start) as usize);
                h = rest;
                let (points_part, rest) =
                    std::mem::take(&mut p).split_at_mut((pr.end - pr.start) as usize);
                p = rest;
                Ok((part, points_part))
            })
        };
        (packed, headers, points)
    }

    /// Packs `s` by `plan`, and by the plans after it until one is done: the
    /// plans' layouts and strides in order, and the last one's contents.
    fn pack_until_done(s: &[Segment], mut plan: PackPlan) -> (Vec<(bool, bool)>, Contents) {
        let mut plans = Vec::new();
        loop {
            plans.push((plan.planar, plan.stride.is_some()));
            match pack_bytes(s, &plan).0.unwrap() {
                Packing::Done(contents) => return (plans, contents),
                Packing::Again(again) => plan = plan.again(&s, again),
            }
        }
    }

    #[test]
    fn a_planar_plan_packs_two_texels_a_header_and_two_points_a_texel() {
        use crate::Bezier;
        use glam::DVec3;
        let bezier = |i: usize, n: usize| -> Segment {
            let pts = (0..=n)
                .map(|k| DVec3::new(i as f64 + k as f64 * 0.37, (k * k) as f64 + 0.1, 0.0))
                .collect();
            Bezier::new(pts).unwrap().into()
        };
        // Degrees 1 to 3 (2 to 4 points), enough segments for several parts.
        let segments: Vec<Segment> = (0..100_000).map(|i| bezier(i, 1 + i % 3)).collect();
        let mut wide = Packed::default();
        pack(&segments, 0, &mut wide).unwrap();
        for plan in [
            PackPlan::new(&segments.as_slice(), 0..segments.len(), true),
            PackPlan::strided(0..segments.len(), true),
        ] {
            let strided = plan.stride.is_some();
            let (packed, headers, points) = pack_bytes(&segments, &plan);
            assert_eq!(
                packed.unwrap(),
                Packing::Done(Contents {
                    degrees: Degrees::Low,
                    planar: true
                })
            );
            let headers: &[GpuPlanarSegment] = bytemuck::cast_slice(&headers);
            let points: &[[f32; 2]] = bytemuck::cast_slice(&points);
            let mut next = 0;
            for (i, (h, w)) in headers.iter().zip(&wide.segments).enumerate() {
                let xy = |v: [f32; 3]| [v[0], v[1]];
                assert_eq!(
                    (h.origin, h.start, h.end, h.info),
                    (xy(w.origin), xy(w.start), xy(w.end), w.info),
                    "segment {i}"
                );
                let k = w.info as usize + 1;
                // Each from an even point: 4 each (strided), or its own points
                // rounded up to a whole texel.
                let room = if strided { 4 } else { k.next_multiple_of(2) };
                assert_eq!(h.first_point as usize, next, "segment {i}");
                let at = w.first_point as usize;
                let mine = &points[next..next + room];
                for (q, p) in mine.iter().zip(&wide.points[at..at + k]) {
                    assert_eq!(*q, [p[0], p[1]], "segment {i}");
                }
                assert!(mine[k..].iter().all(|q| *q == [0.0; 2]), "segment {i}");
                next += room;
            }
            assert_eq!(next, plan.points);
        }
    }

    #[test]
    fn a_planar_plan_is_given_up_at_a_z_that_is_not_plus_zero() {
        use crate::Bezier;
        use glam::DVec3;
        let cubic = |i: usize, z: [f64; 4]| -> Segment {
            let pts = (0..4)
                .map(|k| DVec3::new(i as f64 + k as f64, (k * k) as f64, z[k]))
                .collect();
            Bezier::new(pts).unwrap().into()
        };
        // Enough segments for several parts (threads): each part's segments count.
        let mut segments: Vec<Segment> = (0..100_000).map(|i| cubic(i, [0.0; 4])).collect();
        let n = segments.len();
        let planar = |degrees| Contents {
            degrees,
            planar: true,
        };
        let wide = |degrees| Contents {
            degrees,
            planar: false,
        };
        let strided = || PackPlan::strided(0..n, true);
        assert_eq!(
            pack_until_done(&segments, strided()),
            (vec![(true, true)], planar(Degrees::Cubic))
        );
        // A wide plan is read as wide, whatever it holds.
        assert_eq!(
            pack_bytes(&segments, &PackPlan::strided(0..n, false))
                .0
                .unwrap(),
            Packing::Done(wide(Degrees::Cubic))
        );
        // One z off the plane, in the last part: its origin's (and points'), all
        // of them, or only its inner points' (the box's centre and the ends at
        // +0); then packed wide, strided still.
        for z in [[0.0, 0.0, 1e-30, 0.0], [1.0; 4], [0.0, 1.0, -1.0, 0.0]] {
            segments[n - 1] = cubic(n - 1, z);
            assert_eq!(
                pack_bytes(&segments, &strided()).0.unwrap(),
                Packing::Again(Again {
                    wider: false,
                    off_plane: true
                })
            );
            assert_eq!(
                pack_until_done(&segments, strided()),
                (vec![(true, true), (false, true)], wide(Degrees::Cubic))
            );
        }
        // -0 everywhere: the start and end stay -0 (the relative points are +0),
        // which the planar layout would give as +0; so it is not planar.
        segments[n - 1] = cubic(n - 1, [-0.0; 4]);
        assert_eq!(
            pack_until_done(&segments, strided()).1,
            wide(Degrees::Cubic)
        );
        // A segment of more points too (another part): whichever the parts met
        // first, the plans end in the wide, dense one.
        segments[30_000] = Bezier::from_2d(&[[0.0, 0.0]; 6]).unwrap().into();
        let (plans, contents) = pack_until_done(&segments, strided());
        assert_eq!(plans.last(), Some(&(false, false)));
        assert!(plans.len() <= 3, "{plans:?}");
        assert_eq!(contents, wide(Degrees::Any));
        // Planar, a dense plan from the start.
        segments[n - 1] = cubic(n - 1, [0.0; 4]);
        assert_eq!(
            pack_until_done(&segments, strided()),
            (vec![(true, true), (true, false)], planar(Degrees::Any))
        );
    }

    #[test]
    fn strided_packing_gives_each_segment_a_cubics_room() {
        use crate::Bezier;
        use glam::DVec3;
        let bezier = |i: usize, n: usize| -> Segment {
            let pts = (0..=n)
                .map(|k| DVec3::new(i as f64, k as f64, 0.5))
                .collect();
            Bezier::new(pts).unwrap().into()
        };
        // Degrees 1 to 3, enough segments for several parts (threads).
        let mut segments: Vec<Segment> = (0..100_000).map(|i| bezier(i, 1 + i % 3)).collect();
        let strided = |s: &[Segment], out: &mut Packed| {
            pack_planned(s, &PackPlan::strided(0..s.len(), false), 5, out)
        };
        let held = |degrees, planar| Packing::Done(Contents { degrees, planar });
        const WIDER_AGAIN: Packing = Packing::Again(Again {
            wider: true,
            off_plane: false,
        });
        let (mut dense, mut p) = (Packed::default(), Packed::default());
        pack(&segments, 0, &mut dense).unwrap();
        assert_eq!(
            strided(&segments, &mut p).unwrap(),
            held(Degrees::Low, false)
        );
        assert_eq!(p.points.len(), 4 * segments.len());
        for (i, (h, d)) in p.segments.iter().zip(&dense.segments).enumerate() {
            assert_eq!(h.first_point as usize, 4 * i, "segment {i}");
            assert_eq!(
                (h.origin, h.start, h.end, h.info),
                (d.origin, d.start, d.end, d.info)
            );
            let k = h.info as usize + 1;
            let at = d.first_point as usize;
            assert_eq!(p.points[4 * i..4 * i + k], dense.points[at..at + k]);
            assert!(
                p.points[4 * i + k..4 * i + 4]
                    .iter()
                    .all(|q| *q == [0.0; 4])
            );
        }
        let cubics: Vec<Segment> = (0..100).map(|i| bezier(i, 3)).collect();
        assert_eq!(
            strided(&cubics, &mut p).unwrap(),
            held(Degrees::Cubic, false)
        );
        // A segment of more points stops it (in any part; the others stop when
        // they see its flag), unless an error comes first in batch order — which
        // the dense packing after it then reports, if the flag stopped the part
        // before the error.
        segments[70_000] = bezier(70_000, 5);
        assert_eq!(strided(&segments, &mut p).unwrap(), WIDER_AGAIN);
        let far = || -> Segment { Bezier::from_2d(&[[0.0, 0.0], [1e300, 0.0]]).unwrap().into() };
        segments[90_000] = far();
        assert_eq!(strided(&segments, &mut p).unwrap(), WIDER_AGAIN);
        segments[20_000] = far();
        let first_error = |r: Result<()>| {
            matches!(
                r,
                Err(Error::Segment {
                    segment: 20_005,
                    ..
                })
            )
        };
        match strided(&segments, &mut p) {
            Ok(Packing::Again(_)) => assert!(first_error(pack(&segments, 5, &mut p))),
            other => {
                let shown = format!("{other:?}");
                assert!(first_error(other.map(|_| ())), "{shown}");
            }
        }
    }
}
