//! What the passes read in textures rather than storage buffers. On lavapipe a
//! storage-buffer load whose address differs between lanes is a loop over the
//! lanes, about 4 ms per word per 1M segments; a texel fetch of four words costs
//! about 2 ms (BENCHMARKS.md, "Input in textures"). Everything is written to
//! buffers as before and copied on the GPU into textures of [`ROW_TEXELS`] texels
//! a row:
//!
//! * The count's and emit's input (shaders/input.wgsl, [`InputTextures`]): the
//!   packed headers, points and bounds, in the layout
//!   [`GpuBatch::from_buffers`](super::GpuBatch::from_buffers) documents or,
//!   for a chunk every z of which is +0, the planar one
//!   ([`GpuPlanarSegment`](super::layout::GpuPlanarSegment)). An uploaded
//!   batch is copied once, at the upload; the host path's and the caller's
//!   buffers in every call, into the workspace's textures.
//! * Adaptive mode's placements, copied after the count (four texels a segment).
//! * The scan's first level ([`ScanQuads`]): the counts, and the block-local
//!   prefixes, four to a texel.
//! * The emit's per-segment words ([`SegmentTexels`]): the scan's counts, and
//!   the offsets and levels, copied after the scan.

/// Texels per row (shaders/ranges.wgsl `ROW_BITS`): texel k at (k mod 2048, k / 2048).
pub(super) const ROW_TEXELS: u32 = 2048;
/// Bytes per texel: four 32-bit words.
pub(super) const TEXEL_BYTES: u64 = 16;
/// Texels per segment header ([`GpuSegment`](super::layout::GpuSegment), 48
/// bytes: three; the most of either layout).
pub(super) const SEGMENT_TEXELS: u64 =
    std::mem::size_of::<super::layout::GpuSegment>() as u64 / TEXEL_BYTES;

/// Texels per segment of adaptive mode's placements (16 words, four texels:
/// shaders/placement.wgsl `PLACEMENT_WORDS`).
pub(super) const PLACEMENT_TEXELS: u64 = super::passes::PLACEMENT_BYTES / TEXEL_BYTES;

/// Texels per header in a layout ([`layout::header_bytes`](super::layout::header_bytes)):
/// three, or planar ([`GpuPlanarSegment`](super::layout::GpuPlanarSegment)) two.
pub(super) fn header_texels(planar: bool) -> u64 {
    super::layout::header_bytes(planar) / TEXEL_BYTES
}

/// Texels of `points` control points in a layout
/// ([`layout::point_bytes`](super::layout::point_bytes)): one each, or planar
/// two to a texel.
pub(super) fn point_texels(points: u64, planar: bool) -> u64 {
    (points * super::layout::point_bytes(planar)).div_ceil(TEXEL_BYTES)
}

/// The most texels one input texture holds on `device`: whole rows, as many as
/// its largest 2D texture has.
pub(super) fn max_texels(device: &wgpu::Device) -> u64 {
    ROW_TEXELS as u64 * device.limits().max_texture_dimension_2d as u64
}

/// One input texture: rows of [`ROW_TEXELS`] texels, room for `capacity`.
#[derive(Debug, Clone)]
pub(super) struct Texels {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    capacity: u64,
    /// Bytes per texel: 16 (`Rgba32Uint`) or 4 (`R32Uint`).
    texel_bytes: u64,
}

impl Texels {
    /// An `Rgba32Uint` texture with room for `texels` texels (at least one;
    /// callers keep it within [`max_texels`]).
    pub fn new(device: &wgpu::Device, label: &str, texels: u64) -> Texels {
        Texels::with_format(device, label, texels, wgpu::TextureFormat::Rgba32Uint)
    }

    /// An `R32Uint` texture, one word a texel: a per-segment array's.
    pub fn words(device: &wgpu::Device, label: &str, texels: u64) -> Texels {
        Texels::with_format(device, label, texels, wgpu::TextureFormat::R32Uint)
    }

    fn with_format(
        device: &wgpu::Device,
        label: &str,
        texels: u64,
        format: wgpu::TextureFormat,
    ) -> Texels {
        let texels = texels.max(1);
        let row = ROW_TEXELS as u64;
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width: texels.min(row) as u32,
                height: texels.div_ceil(row) as u32,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        Texels {
            texture,
            view,
            capacity: texels,
            texel_bytes: format.block_copy_size(None).map_or(TEXEL_BYTES, u64::from),
        }
    }

    /// How many texels it holds.
    pub fn capacity(&self) -> u64 {
        self.capacity
    }

    /// The view the passes bind.
    pub fn view(&self) -> &wgpu::TextureView {
        &self.view
    }

    /// Encodes the copy of the first `texels` texels (16 or 4 bytes each) of
    /// `buffer` (usage `COPY_SRC`) into texels 0 to `texels` − 1: the whole rows,
    /// then the last row's part. `texels` is at most the capacity and the
    /// buffer's.
    pub fn copy_from(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        buffer: &wgpu::Buffer,
        texels: u64,
    ) {
        self.copy_from_at(encoder, buffer, 0, texels);
    }

    /// [`Texels::copy_from`] from byte `offset` of `buffer` (a whole number of
    /// texels).
    pub fn copy_from_at(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        buffer: &wgpu::Buffer,
        offset: u64,
        texels: u64,
    ) {
        let texel_bytes = self.texel_bytes;
        debug_assert!(offset % texel_bytes == 0);
        debug_assert!(texels <= self.capacity && offset + texels * texel_bytes <= buffer.size());
        let row = ROW_TEXELS as u64;
        let rows = texels / row;
        let rest = texels % row;
        let mut copy = |first_row: u64, width: u64, height: u64| {
            encoder.copy_buffer_to_texture(
                wgpu::TexelCopyBufferInfo {
                    buffer,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: offset + first_row * row * texel_bytes,
                        bytes_per_row: Some((row * texel_bytes) as u32),
                        rows_per_image: None,
                    },
                },
                wgpu::TexelCopyTextureInfo {
                    texture: &self.texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d {
                        x: 0,
                        y: first_row as u32,
                        z: 0,
                    },
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::Extent3d {
                    width: width as u32,
                    height: height as u32,
                    depth_or_array_layers: 1,
                },
            );
        };
        if rows > 0 {
            copy(0, row, rows);
        }
        if rest > 0 {
            copy(rows, rest, 1);
        }
    }
}

/// A chunk's input textures: the segment headers ([`header_texels`] a
/// segment), the control points ([`point_texels`]) and, where they were packed
/// with them, the bounds (one a segment).
#[derive(Debug, Clone)]
pub(super) struct InputTextures {
    pub segments: Texels,
    pub points: Texels,
    pub bounds: Option<Texels>,
}

impl InputTextures {
    /// Textures for `segments` segments and `points` points in a layout
    /// (`planar`), and their bounds where `bounds`.
    pub fn new(
        device: &wgpu::Device,
        segments: u64,
        points: u64,
        bounds: bool,
        planar: bool,
    ) -> InputTextures {
        InputTextures {
            segments: Texels::new(device, "segment texels", segments * header_texels(planar)),
            points: Texels::new(device, "point texels", point_texels(points, planar)),
            bounds: bounds.then(|| Texels::new(device, "bound texels", segments)),
        }
    }

    /// Whether they hold `segments` segments and `points` points in a layout (and
    /// bounds).
    pub fn hold(&self, segments: u64, points: u64, bounds: bool, planar: bool) -> bool {
        self.segments.capacity() >= segments * header_texels(planar)
            && self.points.capacity() >= point_texels(points, planar)
            && (!bounds
                || self
                    .bounds
                    .as_ref()
                    .is_some_and(|b| b.capacity() >= segments))
    }

    /// Encodes the copies of `segments` headers, `points` points in a layout
    /// (`planar`) and (where both are given) as many bounds as headers from the
    /// buffers into them.
    pub fn copy_from(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        buffers: (&wgpu::Buffer, &wgpu::Buffer, Option<&wgpu::Buffer>),
        (segments, points): (u64, u64),
        planar: bool,
    ) {
        let (headers, point_buffer, bound_buffer) = buffers;
        self.segments
            .copy_from(encoder, headers, segments * header_texels(planar));
        self.points
            .copy_from(encoder, point_buffer, point_texels(points, planar));
        if let (Some(texels), Some(buffer)) = (&self.bounds, bound_buffer) {
            texels.copy_from(encoder, buffer, segments);
        }
    }
}

/// The count's and scan's results per segment as the emit fetches them: the
/// vertex counts in the scan's copy ([`ScanQuads::counts`], four to a texel),
/// and the first-vertex offsets and levels, copied from their buffers after the
/// scan (one word a texel, segment i at texel i).
#[derive(Debug, Clone)]
pub(super) struct SegmentTexels {
    pub counts: Texels,
    pub offsets: Texels,
    pub levels: Texels,
}

impl SegmentTexels {
    /// Room for `segments` segments, with the counts in `scan`'s.
    pub fn new(device: &wgpu::Device, segments: u64, scan: &ScanQuads) -> SegmentTexels {
        SegmentTexels {
            counts: scan.counts.clone(),
            offsets: Texels::words(device, "offset texels", segments),
            levels: Texels::words(device, "level texels", segments),
        }
    }

    /// Encodes the copies of the first `segments` words of each buffer (the
    /// counts are copied by the scan).
    pub fn copy_from(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        (offsets, levels): (&wgpu::Buffer, &wgpu::Buffer),
        segments: u64,
    ) {
        self.offsets.copy_from(encoder, offsets, segments);
        self.levels.copy_from(encoder, levels, segments);
    }
}

/// The scan's first level read as textures, four values a texel: the counts,
/// and the block-local prefixes before the block sums are added
/// (shaders/scan.wgsl `scan_counts`, `add_block_offsets_quads`).
#[derive(Debug, Clone)]
pub(super) struct ScanQuads {
    pub counts: Texels,
    pub scanned: Texels,
}

impl ScanQuads {
    /// Room for `values` values.
    pub fn new(device: &wgpu::Device, values: u64) -> ScanQuads {
        let texels = values.div_ceil(4);
        ScanQuads {
            counts: Texels::new(device, "count quads", texels),
            scanned: Texels::new(device, "scanned quads", texels),
        }
    }
}

/// The bytes of a buffer of `values` words that the scan copies four to a texel:
/// whole texels.
pub(super) fn quad_bytes(values: u64) -> u64 {
    values.div_ceil(4) * TEXEL_BYTES
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shaders_rows_are_these_rows() {
        assert!(ROW_TEXELS.is_power_of_two());
        let row_bits = format!("const ROW_BITS: u32 = {}u;", ROW_TEXELS.trailing_zeros());
        assert!(
            super::super::shaders::RANGES.contains(&row_bits),
            "{row_bits}"
        );
    }

    #[test]
    fn whole_texels_hold_every_value() {
        assert_eq!(quad_bytes(0), 0);
        assert_eq!(quad_bytes(1), 16);
        assert_eq!(quad_bytes(4), 16);
        assert_eq!(quad_bytes(5), 32);
    }
}
