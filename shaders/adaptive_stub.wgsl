// The count's adaptive entry for the pow2/exact pipeline: never called there
// (its MODE is 0 or 1); the adaptive pipeline appends shaders/adaptive.wgsl
// instead.
fn adaptive_count(index: u32, n: u32, e: i32, tau: f32, ratio: f32, rounds: Rounds) -> u32 {
    return 0u;
}
