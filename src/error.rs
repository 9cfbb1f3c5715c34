//! The crate's error type.

/// Everything that can go wrong in casteljau, each variant naming the offending input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A Bézier segment was given fewer than two control points.
    #[error("a Bézier segment needs at least 2 control points, got {got}")]
    TooFewPoints {
        /// How many points were given.
        got: usize,
    },
    /// A point has a number of coordinates other than 2 or 3.
    #[error("point {point} has {}; points have 2 or 3", coordinates(*.got))]
    BadDimension {
        /// Index of the point within its segment.
        point: usize,
        /// Its number of coordinates.
        got: usize,
    },
    /// Points of one segment disagree on their dimension.
    #[error(
        "point {point} has {got} coordinates but point 0 has {expected}; one segment has one dimension"
    )]
    DimensionMismatch {
        /// Index of the point within its segment.
        point: usize,
        /// The dimension of point 0.
        expected: usize,
        /// The dimension of this point.
        got: usize,
    },
    /// A coordinate or a parameter is NaN or infinite (a tolerance that is not
    /// finite is an [`Error::InvalidArgument`] naming the range it must be in).
    #[error("{what} is not finite")]
    NonFinite {
        /// Which input: e.g. "control point 2", "parameter t".
        what: String,
    },
    /// An interval `[start, end]` with `end <= start`.
    #[error("interval [{start}, {end}] is empty or reversed")]
    BadInterval {
        /// Start of the interval.
        start: f64,
        /// End of the interval.
        end: f64,
    },
    /// A parameter lies outside the domain where the operation is defined.
    #[error("{name} = {value} is outside {domain}")]
    OutOfDomain {
        /// Name of the parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The allowed domain, e.g. "[0, 1]".
        domain: &'static str,
    },
    /// A linear system has no unique solution.
    #[error("singular system: {0}")]
    Singular(&'static str),
    /// An operation defined only up to some degree was given a higher one.
    #[error("{operation} needs degree at most {max}, got {got}")]
    DegreeTooHigh {
        /// The operation.
        operation: &'static str,
        /// The highest supported degree.
        max: usize,
        /// The degree given.
        got: usize,
    },
    /// A count or length argument is out of range.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A segment of a batch is invalid; `source` says why.
    #[error("segment {segment}: {source}")]
    Segment {
        /// Index of the segment in the batch.
        segment: usize,
        /// What is wrong with it.
        source: Box<Error>,
    },
    /// A segment needs a finer subdivision than `max_level` allows.
    #[error(
        "segment {segment} needs subdivision level {needed} (at most 2^{needed} pieces) but max_level is {max_level}"
    )]
    LevelExceeded {
        /// Index of the first such segment.
        segment: usize,
        /// The least `max_level` that allows it: its level in pow2 mode; in exact
        /// and adaptive mode the least `L` with `2^L` at or above the pieces the
        /// mode gives it. Above [`LEVEL_LIMIT`](crate::tessellate::LEVEL_LIMIT),
        /// no `max_level` allows it.
        needed: u32,
        /// The configured maximum.
        max_level: u32,
    },
    /// The tolerance is at or below what the f32 output can honour for a segment:
    /// the rounding of its coordinates and the error of its evaluation in f32 alone
    /// come to `finest`.
    #[error(
        "segment {segment}: tolerance {} cannot be kept in f32 output; the finest this segment allows is just above {}",
        Readable(*.tolerance),
        Readable(*.finest)
    )]
    ToleranceTooFine {
        /// Index of the first such segment.
        segment: usize,
        /// The tolerance asked for.
        tolerance: f64,
        /// The segment's f32 error bound ([`finest_tolerance`](crate::finest_tolerance)):
        /// a tolerance whose f32 value, rounded down, is above it is kept given
        /// enough levels ([`finest_tolerance_within`](crate::finest_tolerance_within)
        /// gives the finest that a `max_level` keeps).
        finest: f64,
    },
    /// A batch needs more vertices than `max_vertices` allows.
    #[error(
        "the batch needs {vertices} vertices, more than max_vertices ({max_vertices}); the largest segments (index: vertices): {}",
        largest.iter().map(|(s, c)| format!("{s}: {c}")).collect::<Vec<_>>().join(", ")
    )]
    VertexBudget {
        /// The vertices counted (the whole batch, or as much as was counted).
        vertices: u64,
        /// The budget.
        max_vertices: u64,
        /// The largest segments, (index, vertex count), largest first (at most 3).
        largest: Vec<(usize, u32)>,
    },
    /// A size beyond what the device or the output format can hold.
    #[error("limit exceeded: {0}")]
    LimitExceeded(String),
    /// No GPU adapter could be found or opened.
    #[error("no GPU adapter: {0}")]
    NoAdapter(String),
    /// wgpu reported a validation error.
    #[error("GPU validation error: {0}")]
    GpuValidation(String),
    /// The GPU ran out of memory.
    #[error("GPU out of memory: {0}")]
    GpuOutOfMemory(String),
    /// The device was lost.
    #[error("GPU device lost: {0}")]
    DeviceLost(String),
    /// Waiting for the GPU (a poll or a buffer map) timed out.
    #[error("GPU timed out after {seconds} s while {during}")]
    Timeout {
        /// What was being waited for.
        during: &'static str,
        /// The timeout.
        seconds: f64,
    },
    /// Any other failure reported by wgpu.
    #[error("GPU error: {0}")]
    Gpu(String),
    /// Writing output failed (disk full, a closed pipe): the I/O error's message.
    #[error("{0}")]
    Io(String),
    /// A coordinate is beyond what the f32 output can hold (finite, but its f32
    /// value, or a convex combination of such values, would not be): past
    /// [`MAX_COORDINATE`](crate::tessellate::budget::MAX_COORDINATE).
    #[error(
        "{what} is beyond what the f32 output can hold (|coordinate| ≤ {:e}: f32's largest, less a margin for the vertices' evaluation)",
        crate::tessellate::budget::MAX_COORDINATE
    )]
    OutOfRange {
        /// Which input: e.g. "control point 2", "Hermite t0".
        what: String,
    },
}

impl Error {
    /// The same error with every segment index it names moved by `offset` (for a
    /// batch tessellated in slices: the index within the whole input).
    pub fn with_segment_offset(self, offset: usize) -> Error {
        match self {
            Error::Segment { segment, source } => Error::Segment {
                segment: segment + offset,
                source,
            },
            Error::LevelExceeded {
                segment,
                needed,
                max_level,
            } => Error::LevelExceeded {
                segment: segment + offset,
                needed,
                max_level,
            },
            Error::ToleranceTooFine {
                segment,
                tolerance,
                finest,
            } => Error::ToleranceTooFine {
                segment: segment + offset,
                tolerance,
                finest,
            },
            Error::VertexBudget {
                vertices,
                max_vertices,
                largest,
            } => Error::VertexBudget {
                vertices,
                max_vertices,
                largest: largest.into_iter().map(|(s, c)| (s + offset, c)).collect(),
            },
            other => other,
        }
    }
}

/// "1 coordinate", "4 coordinates".
pub(crate) fn coordinates(n: usize) -> String {
    format!("{n} coordinate{}", if n == 1 { "" } else { "s" })
}

/// Result with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn check_finite(value: f64, what: impl FnOnce() -> String) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::NonFinite { what: what() })
    }
}

pub(crate) fn check_unit(name: &'static str, value: f64) -> Result<()> {
    check_finite(value, || format!("parameter {name}"))?;
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(Error::OutOfDomain {
            name,
            value,
            domain: "[0, 1]",
        })
    }
}

pub(crate) fn check_interval(start: f64, end: f64) -> Result<()> {
    check_finite(start, || "interval start".into())?;
    check_finite(end, || "interval end".into())?;
    if end > start {
        Ok(())
    } else {
        Err(Error::BadInterval { start, end })
    }
}

/// A number as a person reads it in a message: plain from 1e-4 to below 1e6
/// ("0.25", "5.369656719267375"), in exponent form beyond ("1e-9", "3.4e38").
/// The shortest digits that read back as the same f64, either way.
#[doc(hidden)]
#[derive(Debug, Clone, Copy)]
pub struct Readable(pub f64);

/// [`Readable`] for an f32: by the same rule, the shortest digits that read back
/// as the same f32 ("1.1377778", "3.36e32").
#[doc(hidden)]
#[derive(Debug, Clone, Copy)]
pub struct ReadableF32(pub f32);

/// Whether [`Readable`] and [`ReadableF32`] write `x` plainly: zero, not finite,
/// or from 1e-4 to below 1e6, compared in `x`'s own type (the f32 nearest 1e-4
/// lies below 1e-4 as an f64, and reads "0.0001").
macro_rules! plain {
    ($x:expr) => {
        $x == 0.0 || !$x.is_finite() || (1e-4..1e6).contains(&$x.abs())
    };
}

impl std::fmt::Display for Readable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if plain!(x) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

impl std::fmt::Display for ReadableF32 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if plain!(x) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_in_messages_read_as_typed() {
        let read = |x: f64| Readable(x).to_string();
        assert_eq!(read(0.25), "0.25");
        assert_eq!(read(1e-4), "0.0001");
        assert_eq!(read(5.369656719267375), "5.369656719267375");
        assert_eq!(read(999999.5), "999999.5");
        assert_eq!(read(1e6), "1e6");
        assert_eq!(read(1e-9), "1e-9");
        assert_eq!(read(-2.5e-5), "-2.5e-5");
        assert_eq!(read(0.0), "0");
        // Either form reads back as the same number.
        for x in [0.1, 1.0 / 3.0, 6.0701638169497275e-5, 3.4028234663852886e38] {
            assert_eq!(read(x).parse::<f64>().unwrap(), x);
        }
        // An f32 in its own shortest digits, by the same rule.
        let read32 = |x: f32| ReadableF32(x).to_string();
        assert_eq!(read32(1.1377778), "1.1377778");
        assert_eq!(read32(1e-4), "0.0001");
        assert_eq!(read32(3.36e32), "3.36e32");
        assert_eq!(read32(0.001008), "0.001008");
        assert_eq!(read32(f32::MAX), "3.4028235e38");
        let e = Error::ToleranceTooFine {
            segment: 3,
            tolerance: 0.25,
            finest: 5.369656719267375,
        };
        assert_eq!(
            e.to_string(),
            "segment 3: tolerance 0.25 cannot be kept in f32 output; the finest this segment \
             allows is just above 5.369656719267375"
        );
    }
}
