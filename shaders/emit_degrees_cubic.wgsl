// The per-segment emit's other degrees than 3, for batches of cubics alone
// (appended to shaders/emit.wgsl instead of emit_degrees_low.wgsl or
// emit_degrees_any.wgsl): there are none, so no other degree's code is in the
// pipeline — lavapipe runs it, masked, for every cubic too (about 8 % of the
// pass on 1M cubics).

const CUBICS_ONLY: bool = true;

fn emit_other_degrees(segment: Segment, first: u32, pieces: u32) {}
