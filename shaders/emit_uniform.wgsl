// The pow2/exact side of the emit pass (appended to shaders/emit.wgsl instead of
// shaders/emit_placed.wgsl): no segment is placed, so none of adaptive mode's
// function-local arrays is in the pipeline.

fn is_placed(index: u32) -> bool {
    return false;
}

fn placed_parameter_of(index: u32, k: u32, pieces: u32) -> u32 {
    return 0u;
}

fn emit_placed(segment: Segment, index: u32, first: u32, pieces: u32) {}
