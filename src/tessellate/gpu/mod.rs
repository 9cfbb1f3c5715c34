//! GPU tessellator.
