// Adaptive mode's side of the emit pass (appended to shaders/emit.wgsl for
// adaptive mode's pipelines only): the placed parameters of a segment whose
// placement the count wrote (shaders/placement.wgsl).

// Segment `index`'s placement.
fn load_placement(index: u32) -> Words {
    // Straight-line loads (no loop to count against lavapipe's cap).
    let at = params.placement_base + index * PLACEMENT_WORDS;
    return Words(
        vec4<u32>(levels[at], levels[at + 1u], levels[at + 2u], levels[at + 3u]),
        vec4<u32>(levels[at + 4u], levels[at + 5u], levels[at + 6u], levels[at + 7u]),
        vec4<u32>(levels[at + 8u], levels[at + 9u], levels[at + 10u], levels[at + 11u]),
        vec4<u32>(levels[at + 12u], levels[at + 13u], levels[at + 14u], levels[at + 15u]),
    );
}

// Whether segment `index` has a placement (adaptive mode, not uniform): the flag
// half of its last word.
fn is_placed(index: u32) -> bool {
    return params.mode == 2u
        && (levels[params.placement_base + index * PLACEMENT_WORDS + 15u] >> 16u) == 0u;
}

// The written parameter of vertex k of `pieces` of placed segment `index`.
fn placed_parameter_of(index: u32, k: u32, pieces: u32) -> u32 {
    if pieces <= LISTED {
        return listed_parameter(params.placement_base + index * PLACEMENT_WORDS, k, pieces);
    }
    var bin = 0u;
    return placed_parameter(load_placement(index), k, pieces, &bin);
}

// Breakpoint k of `pieces` (at most LISTED) of the placement at `at`, written as
// its breakpoints.
fn listed_parameter(at: u32, k: u32, pieces: u32) -> u32 {
    if k >= pieces {
        return 16777216u;
    }
    if k == 0u {
        return 0u;
    }
    return levels[at + k - 1u];
}

// The interior vertices of placed segment `index`.
fn emit_placed(segment: Segment, index: u32, first: u32, pieces: u32) {
    if pieces <= LISTED {
        emit_listed(segment, params.placement_base + index * PLACEMENT_WORDS, first, pieces);
        return;
    }
    let words = load_placement(index);
    var bin = 0u;
    if CUBICS_ONLY {
        // The points in registers and the triangle inline, as `vertex` computes
        // a cubic's (the same bits), without `Curve`'s array and the general
        // degree's triangle, which lavapipe runs masked for every cubic.
        let c = load_cubic(segment);
        for (var k = 1u; k < pieces; k += 1u) {
            let t = f32(placed_parameter(words, k, pieces, &bin)) * GRID;
            store(first + k, cubic_vertex(c, t));
        }
        return;
    }
    let c = load_curve(segment);
    for (var k = 1u; k < pieces; k += 1u) {
        store(first + k, vertex(segment, c, k, pieces, placed_parameter(words, k, pieces, &bin)));
    }
}

// The interior vertices of a placed segment written as its breakpoints (at `at`).
// A loop of its own, beside emit_placed's: one loop choosing per vertex between
// the loaded breakpoint and the table's made the emit 10 % slower on lavapipe
// (1M cubics at 0.25: 154-160 ms against 139-148, alternated in the same minutes).
fn emit_listed(segment: Segment, at: u32, first: u32, pieces: u32) {
    if CUBICS_ONLY {
        let c = load_cubic(segment);
        for (var k = 1u; k < pieces; k += 1u) {
            store(first + k, cubic_vertex(c, f32(levels[at + k - 1u]) * GRID));
        }
        return;
    }
    let c = load_curve(segment);
    for (var k = 1u; k < pieces; k += 1u) {
        store(first + k, vertex(segment, c, k, pieces, levels[at + k - 1u]));
    }
}
