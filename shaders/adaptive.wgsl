// Adaptive mode's count (appended to shaders/count.wgsl for the adaptive count
// pipeline; the other modes' pipeline appends shaders/adaptive_stub.wgsl, so that
// their count carries none of this code or its function-local arrays).
// The mirror of src/tessellate/adaptive.rs (`structure` and the piece check):
// change both together. Its module docs derive the bound and its f32 error.

// The most pieces a placement has: it is tried wherever the uniform count is
// more than one, and kept with fewer pieces than that count and at most this
// many. lavapipe ends an invocation's loops after 65535 iterations in all (each
// loop entry costs its iterations plus one); a round of P pieces costs at most
// about 3P + 40 (the loop that checks and measures the pieces, and its bin
// searches), and an invocation runs at most ROUNDS − 2 rounds (`count_round`),
// so 512 pieces stay near 13,000.
// A check loop that did not reach its end is never taken as a pass.
const ADAPTIVE_PIECES: u32 = 512u;
const ROUNDS: u32 = 10u;
const BIAS: f32 = 1.02;
// The growth after a second failure at N pieces (src/tessellate/adaptive.rs
// `GROWTH`).
const GROWTH: u32 = 16u;
// The f32 error of the piece check, in units of u·h·E.
const CHECK_ERROR: f32 = 128.0;
// The multiple of u·E below which a tangent counts as vanishing, and of
// u·(E + |Q''| + E·|Q''|/|Q'|) below which a normal part counts as none (`sample`).
const NOISE: f32 = 256.0;

// A quadratic's or cubic's control point differences, scaled (units of 2^e).
struct Hodograph {
    e0: vec3<f32>,
    e1: vec3<f32>,
    e2: vec3<f32>,
    cubic: bool,
    // the largest |e_i|
    largest: f32,
}

fn lerp3(x: vec3<f32>, y: vec3<f32>, t: f32) -> vec3<f32> {
    return (1.0 - t) * x + t * y;
}

// The segments whose count is left to a later pass, in two lists that the
// passes take in turn: list r (the half r % 2 of `list`, from (r % 2)·segment_count)
// holds those whose next round is r. The first count lists in list 1 the segments whose
// first placement fails its check; the pass of list 1 (`count_retry`) counts them
// again from the first round (measuring it) through the second, and lists in
// list 2 those whose second round failed, with the state the third starts from
// (its placement's words and, in the count's word, its pieces and the least
// count: `defer_round`); the pass of list 2 (`count_round`) runs their remaining
// rounds from that state. So the later rounds run on the segments that need
// them, side by side, instead of holding up the lanes beside them that passed:
// on lavapipe a group of 8 lanes runs a loop as often as its slowest lane needs
// (in one pass, 85 % of the groups held a segment that needed more than one
// round). (A pass for each later round took no less time on 1M cubics, and each
// pass costs lavapipe about 0.1 ms whatever its size: with ten passes in all,
// 2,000 cubics took 3 ms where three take 2.)
struct Retries {
    // the lengths of the lists in the halves 0 and 1 of `list` (list 2's and
    // list 1's)
    count: array<atomic<u32>, 2>,
    // the round whose list the retry pass after `retry_dispatch` takes (which
    // advances it)
    round: u32,
    unused: u32,
    list: array<u32>,
}
@group(0) @binding(7) var<storage, read_write> retries: Retries;

// The next retry pass's workgroups, for its indirect dispatch: as many as its
// list needs, over a 2D grid as `dispatch_linear` lays them out (an invocation
// past the list costs lavapipe the zeroing of this code's function-local
// arrays). It advances the round and empties the list the pass fills.
@group(0) @binding(8) var<storage, read_write> retry_groups: array<u32, 4>;
@compute @workgroup_size(1)
fn retry_dispatch() {
    let round = retries.round + 1u;
    retries.round = round;
    let listed = min(atomicLoad(&retries.count[round % 2u]), params.segment_count);
    atomicStore(&retries.count[(round + 1u) % 2u], 0u);
    let groups = (listed + 63u) / 64u;
    retry_groups[0] = min(groups, 65535u);
    retry_groups[1] = (groups + 65534u) / 65535u;
    retry_groups[2] = 1u;
}

// Segment `i` of the list the current retry pass takes, if there is one.
fn listed_segment(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    let i = linear_index(gid, groups);
    let round = retries.round;
    if i < min(atomicLoad(&retries.count[round % 2u]), params.segment_count) {
        return retries.list[(round % 2u) * params.segment_count + i];
    }
    return DEFERRED;
}

// The pass of list 1: each segment counted again from the first round (the
// first count stopped at its first failing piece), through the second.
@compute @workgroup_size(64)
fn count_retry(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let index = listed_segment(gid, groups);
    if index != DEFERRED {
        count_segment(index, Rounds(0u, 1u, false));
    }
}

// The pass of list 2 (retries.round): the rounds from the third of each segment,
// from the state the second stored.
@compute @workgroup_size(64)
fn count_round(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let index = listed_segment(gid, groups);
    if index != DEFERRED {
        let round = retries.round;
        count_segment(index, Rounds(round, ROUNDS - 1u, true));
    }
}

// The vertex count of segment `index` in adaptive mode (0: over max_level), its
// placement written, from `rounds`. DEFERRED where those rounds did not settle
// it (no count written; after the second round, the next one's state): the
// segment is listed for the pass of round rounds.last + 1. The first count defers a segment at its first failing piece,
// without measuring its pieces or storing a state.
fn adaptive_count(index: u32, n: u32, e: i32, tau: f32, ratio: f32, rounds: Rounds) -> u32 {
    let pieces = exact_pieces(ratio);
    var total = pieces;
    var placed = 0u;
    let all_ones = vec4<u32>(0xffffffffu);
    let uniform_words = Words(all_ones, all_ones, all_ones, all_ones);
    var words = uniform_words;
    if (n == 2u || is_cubic(n)) && pieces >= 2u {
        let base = first_point_of(index);
        let q0 = scale3(point_of(base), -e);
        let q1 = scale3(point_of(base + 1u), -e);
        let q2 = scale3(point_of(base + 2u), -e);
        var h: Hodograph;
        h.e0 = q1 - q0;
        h.e1 = q2 - q1;
        h.cubic = is_cubic(n);
        if h.cubic {
            h.e2 = scale3(point_of(base + 3u), -e) - q2;
        }
        h.largest = max(max(length(h.e0), length(h.e1)), length(h.e2));
        // (A placement has fewer pieces than the uniform count and at most
        // ADAPTIVE_PIECES.)
        let fewer = min(pieces, ADAPTIVE_PIECES + 1u);
        placed = adaptive_placement(index, h, tau, fewer, rounds, &words);
        if placed == DEFERRED {
            let list = (rounds.last + 1u) % 2u;
            let at = atomicAdd(&retries.count[list], 1u);
            retries.list[list * params.segment_count + at] = index;
        }
    }
    // The placement's one store, by every invocation: on lavapipe every store
    // runs whether or not a lane takes its branch (so the uniform count's, a
    // listed placement's and a table's, as three, cost all three), and each is a
    // loop over the lanes.
    if placed == 0u {
        words = uniform_words;
    }
    write_placement(index, words);
    if placed == DEFERRED {
        return DEFERRED;
    }
    if placed != 0u {
        total = placed;
    }
    if total == 0u || total > (1u << params.max_level) {
        return 0u;
    }
    return total + 1u;
}

// Segment `index`'s placement, in straight-line stores (no loop to be cut short).
fn write_placement(index: u32, w: Words) {
    let at = params.placement_base + index * PLACEMENT_WORDS;
    levels[at] = w.a.x;
    levels[at + 1u] = w.a.y;
    levels[at + 2u] = w.a.z;
    levels[at + 3u] = w.a.w;
    levels[at + 4u] = w.b.x;
    levels[at + 5u] = w.b.y;
    levels[at + 6u] = w.b.z;
    levels[at + 7u] = w.b.w;
    levels[at + 8u] = w.c.x;
    levels[at + 9u] = w.c.y;
    levels[at + 10u] = w.c.z;
    levels[at + 11u] = w.c.w;
    levels[at + 12u] = w.d.x;
    levels[at + 13u] = w.d.y;
    levels[at + 14u] = w.d.z;
    levels[at + 15u] = w.d.w;
}

// Segment `index`'s placement as `write_placement` stored it.
fn stored_placement(index: u32) -> Words {
    let at = params.placement_base + index * PLACEMENT_WORDS;
    return Words(
        vec4<u32>(levels[at], levels[at + 1u], levels[at + 2u], levels[at + 3u]),
        vec4<u32>(levels[at + 4u], levels[at + 5u], levels[at + 6u], levels[at + 7u]),
        vec4<u32>(levels[at + 8u], levels[at + 9u], levels[at + 10u], levels[at + 11u]),
        vec4<u32>(levels[at + 12u], levels[at + 13u], levels[at + 14u], levels[at + 15u]),
    );
}

// A placement's words: `listed`, its breakpoints (with word 15 0: placed),
// else its table w.
fn finished(w: Words, breakpoints: Words, listed: bool) -> Words {
    return Words(
        select(w.a, breakpoints.a, listed),
        select(w.b, breakpoints.b, listed),
        select(w.c, breakpoints.c, listed),
        select(w.d, breakpoints.d, listed),
    );
}

// `words` with word j (0 to 15) set to x where `on`.
fn with_word(words: Words, j: u32, x: u32, on: bool) -> Words {
    let at = vec4<u32>(select(PLACEMENT_WORDS, j, on));
    let v = vec4<u32>(x);
    let lanes = vec4<u32>(0u, 1u, 2u, 3u);
    return Words(
        select(words.a, v, lanes == at),
        select(words.b, v, lanes + 4u == at),
        select(words.c, v, lanes + 8u == at),
        select(words.d, v, lanes + 12u == at),
    );
}

// A density sample at t: the density sqrt(|Q''⊥(t)|/8)·root, and the tangent
// and |Q''| there (for the turns between samples: `add_sample`).
struct Sample {
    rho: f32,
    d1: vec3<f32>,
    d2_length: f32,
}

// The sample at t. |Q''⊥(t)| is the part of Q'' normal to the tangent; where the
// tangent vanishes, all of |Q''| (a piece across a cusp needs that), but at the
// segment's ends, where the tangent's limit is the direction of Q'' itself: 0
// (src/tessellate/adaptive.rs `normal_curvature`); and none below the rounding
// noise. t is a constant at every call once inlined.
fn sample(h: Hodograph, t: f32, root: f32) -> Sample {
    let s = 1.0 - t;
    var d1: vec3<f32>;
    var d2: vec3<f32>;
    if h.cubic {
        d1 = 3.0 * (s * s * h.e0 + 2.0 * s * t * h.e1 + t * t * h.e2);
        d2 = 6.0 * (s * (h.e1 - h.e0) + t * (h.e2 - h.e1));
    } else {
        d1 = 2.0 * (s * h.e0 + t * h.e1);
        d2 = 2.0 * (h.e1 - h.e0);
    }
    let tt = dot(d1, d1);
    let d2_length = length(d2);
    var normal = d2_length;
    // Below the rounding noise, a vanishing tangent and no normal part
    // (src/tessellate/adaptive.rs `normal_curvature`, `NOISE`).
    let noise = NOISE * U;
    let still = noise * h.largest;
    if tt > still * still {
        normal = length(d2 - (dot(d2, d1) / tt) * d1);
        let noise_floor = noise * (h.largest + d2_length + h.largest * d2_length / sqrt(tt));
        if !(normal > noise_floor) {
            normal = 0.0;
        }
    } else if t == 0.0 || t == 1.0 {
        normal = 0.0;
    }
    return Sample(sqrt(normal * 0.125) * root, d1, d2_length);
}

fn norm1(x: vec3<f32>) -> f32 {
    return abs(x.x) + abs(x.y) + abs(x.z);
}

// Whether v projects onto the chord c within it, for the exact points (the
// computed v·c against the margin m: src/tessellate/adaptive.rs).
fn projects_within(v: vec3<f32>, c: vec3<f32>, l2: f32, span: f32, unit_error: f32) -> bool {
    let s = dot(v, c);
    let reach = norm1(v);
    let m = unit_error * (3.0 * span + reach) + 8.0 * U * span * (span + reach);
    return s >= m && s <= l2 - m;
}

// The hull's distance to the chord, for v.
fn to_chord(v: vec3<f32>, c: vec3<f32>, inverse: f32) -> f32 {
    return length(v - clamp(dot(v, c) * inverse, 0.0, 1.0) * c);
}

// The Hausdorff bound of a piece whose interior control points relative to its
// first are v0 (and v1 for a cubic) and whose chord is c, each off by at most
// `unit_error` as computed here.
fn distance_bound(v0: vec3<f32>, v1: vec3<f32>, cubic: bool, c: vec3<f32>, unit_error: f32) -> f32 {
    let l2 = dot(c, c);
    let span = norm1(c);
    // A chord below 2^-50 (c is the chord over the piece's length, in scaled
    // units) is taken as a point: λ = 0.
    let chord = l2 > 0x1p-100f;
    var inverse = 0.0;
    if chord {
        inverse = 1.0 / l2;
    }
    var inside = chord && projects_within(v0, c, l2, span, unit_error);
    if cubic {
        inside = inside && projects_within(v1, c, l2, span, unit_error);
    }
    if !inside {
        var d = to_chord(v0, c, inverse);
        if cubic {
            d = max(d, to_chord(v1, c, inverse));
        }
        return d;
    }
    let w0 = length(v0 - dot(v0, c) * inverse * c);
    if !cubic {
        return 0.5 * w0;
    }
    let w1 = length(v1 - dot(v1, c) * inverse * c);
    return 4.0 / 9.0 * max(w0, w1) + 11.0 / 36.0 * min(w0, w1);
}

// The piece [a, b] (2^-24 units) against tau: its bound with the margin and the
// f32 error, over tau.
fn piece_ratio(h: Hodograph, a: u32, b: u32, tau: f32) -> f32 {
    let ta = f32(a) * GRID;
    let tb = f32(b) * GRID;
    let len = f32(b - a) * GRID;
    let unit_error = CHECK_ERROR * U * h.largest;
    var d: f32;
    if h.cubic {
        let a0 = lerp3(h.e0, h.e1, ta);
        let a1 = lerp3(h.e1, h.e2, ta);
        let b0 = lerp3(h.e0, h.e1, tb);
        let b1 = lerp3(h.e1, h.e2, tb);
        let g0 = lerp3(a0, a1, ta);
        let g1 = lerp3(a0, a1, tb);
        let g2 = lerp3(b0, b1, tb);
        let v1 = g0 + g1;
        d = distance_bound(g0, v1, true, v1 + g2, unit_error);
    } else {
        let g0 = lerp3(h.e0, h.e1, ta);
        let g1 = lerp3(h.e0, h.e1, tb);
        d = distance_bound(g0, g0, false, g0 + g1, unit_error);
    }
    return (d * MARGIN + unit_error) * len / tau;
}

// The pieces that piece [a, b] (2^-24 units), whose ratio is `ratio`, needs: its
// bound is a part quadratic in its length (the curve's, r2) and a part linear in
// it (the check's f32 error, r1), so m pieces of it have r2/m² + r1/m, and m =
// (r1 + sqrt(r1² + 4·r2))/2 makes that 1 (src/tessellate/adaptive.rs
// `piece_mass`).
fn piece_mass(h: Hodograph, a: u32, b: u32, tau: f32, ratio: f32) -> f32 {
    let r1 = CHECK_ERROR * U * h.largest * (f32(b - a) * GRID) / tau;
    let r2 = max(ratio - r1, 0.0);
    return 0.5 * (r1 + sqrt(r1 * r1 + 4.0 * r2));
}

fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

// The placement of a cumulative mass table: floor(T[i]/T[BINS]·MASS + 1/2),
// non-decreasing (uniform for no mass).
fn quantize(table: ptr<function, array<f32, 33>>) -> Words {
    // Straight-line code: each T[i] read at a constant index once inlined (a
    // loop's run-time index keeps the arrays in memory on lavapipe). The
    // arguments are evaluated in order, T[1] first.
    var previous = 0u;
    return Words(
        vec4<u32>(
            quantized_pair(table, 1u, &previous), quantized_pair(table, 3u, &previous),
            quantized_pair(table, 5u, &previous), quantized_pair(table, 7u, &previous),
        ),
        vec4<u32>(
            quantized_pair(table, 9u, &previous), quantized_pair(table, 11u, &previous),
            quantized_pair(table, 13u, &previous), quantized_pair(table, 15u, &previous),
        ),
        vec4<u32>(
            quantized_pair(table, 17u, &previous), quantized_pair(table, 19u, &previous),
            quantized_pair(table, 21u, &previous), quantized_pair(table, 23u, &previous),
        ),
        vec4<u32>(
            quantized_pair(table, 25u, &previous), quantized_pair(table, 27u, &previous),
            quantized_pair(table, 29u, &previous), quantized_mass(table, 31u, &previous),
        ),
    );
}

// The placement's T[i] of the table, at least *previous, which it becomes.
fn quantized_mass(table: ptr<function, array<f32, 33>>, i: u32, previous: ptr<function, u32>) -> u32 {
    let total = (*table)[BINS];
    var x = f32(i * MASS) / f32(BINS);
    if total > 0.0 {
        x = (*table)[i] * (f32(MASS) / total);
    }
    let m = clamp(u32(floor(x + 0.5)), *previous, MASS);
    *previous = m;
    return m;
}

// T[i] and T[i + 1] in one word (low half first).
fn quantized_pair(table: ptr<function, array<f32, 33>>, i: u32, previous: ptr<function, u32>) -> u32 {
    let low = quantized_mass(table, i, previous);
    return low | (quantized_mass(table, i + 1u, previous) << 16u);
}

// Adds `mass`, spread evenly over [a, b] (2^-24 units), to the bins: to each bin
// `per` times its overlap with [a, b], in straight-line code, each bin at a
// constant index once inlined (a loop over the bins that [a, b] meets indexes
// the array at run time, which keeps it in memory on lavapipe).
fn spread(bins: ptr<function, array<f32, 32>>, a: u32, b: u32, mass: f32) {
    let per = mass / f32(b - a);
    spread_bin(bins, 0u, a, b, per);
    spread_bin(bins, 1u, a, b, per);
    spread_bin(bins, 2u, a, b, per);
    spread_bin(bins, 3u, a, b, per);
    spread_bin(bins, 4u, a, b, per);
    spread_bin(bins, 5u, a, b, per);
    spread_bin(bins, 6u, a, b, per);
    spread_bin(bins, 7u, a, b, per);
    spread_bin(bins, 8u, a, b, per);
    spread_bin(bins, 9u, a, b, per);
    spread_bin(bins, 10u, a, b, per);
    spread_bin(bins, 11u, a, b, per);
    spread_bin(bins, 12u, a, b, per);
    spread_bin(bins, 13u, a, b, per);
    spread_bin(bins, 14u, a, b, per);
    spread_bin(bins, 15u, a, b, per);
    spread_bin(bins, 16u, a, b, per);
    spread_bin(bins, 17u, a, b, per);
    spread_bin(bins, 18u, a, b, per);
    spread_bin(bins, 19u, a, b, per);
    spread_bin(bins, 20u, a, b, per);
    spread_bin(bins, 21u, a, b, per);
    spread_bin(bins, 22u, a, b, per);
    spread_bin(bins, 23u, a, b, per);
    spread_bin(bins, 24u, a, b, per);
    spread_bin(bins, 25u, a, b, per);
    spread_bin(bins, 26u, a, b, per);
    spread_bin(bins, 27u, a, b, per);
    spread_bin(bins, 28u, a, b, per);
    spread_bin(bins, 29u, a, b, per);
    spread_bin(bins, 30u, a, b, per);
    spread_bin(bins, 31u, a, b, per);
}

// Bin i's part of `spread`: nothing where [a, b] misses it.
fn spread_bin(bins: ptr<function, array<f32, 32>>, i: u32, a: u32, b: u32, per: f32) {
    let low = max(a, i * BIN);
    let high = min(b, (i + 1u) * BIN);
    if high > low {
        (*bins)[i] += per * f32(high - low);
    }
}

// T[i] of the density table from T[i − 1]: bin i − 1's upper sum, the larger of
// sample i − 1's density (`previous`) and sample i's, which it returns; and where
// the tangents at the two point apart (the tangent turns back between them: a
// cusp, or a fold), at least a cusp's, sqrt(|Q''|/8)·root at the larger |Q''|
// (src/tessellate/adaptive.rs `turn_densities`).
fn add_sample(table: ptr<function, array<f32, 33>>, h: Hodograph, i: u32, previous: Sample, root: f32) -> Sample {
    let next = sample(h, f32(i) / f32(BINS), root);
    var mass = max(previous.rho, next.rho);
    let turn = sqrt(max(previous.d2_length, next.d2_length) * 0.125) * root;
    mass = select(mass, max(mass, turn), dot(previous.d1, next.d1) < 0.0);
    (*table)[i] = (*table)[i - 1u] + mass / f32(BINS);
    return next;
}

// Defers segment `index` after a failed round (not the last) to the next, whose
// table is `table` (cumulative, finite) and least count `least`: the placement's
// words that round computes at its start go to *out (which the caller stores in
// the placement's), its pieces and `least` to the count's word, and it returns
// DEFERRED; or it returns 0 where that round would take the uniform count
// `uniform`.
fn defer_round(index: u32, table: ptr<function, array<f32, 33>>, least: u32, uniform: u32, out: ptr<function, Words>) -> u32 {
    // (A round after the first has no bias.)
    let want = max(ceil((*table)[BINS]), f32(least));
    if !(want < f32(uniform)) {
        return 0u;
    }
    *out = quantize(table);
    // (Both below 2^16: want < uniform ≤ ADAPTIVE_PIECES + 1, and least at most
    // 17/16 of a round's pieces.)
    counts[index] = u32(want) | (least << 16u);
    return DEFERRED;
}

// The placement of segment `index` with hodograph h for the scaled tolerance tau
// and the uniform count `uniform` (> 1), its `rounds`: its pieces, its
// placement's words in *out; 0 where it takes the uniform count (*out the
// caller's to set); DEFERRED where the rounds' last failed and is not round
// ROUNDS − 1 (its state in *out and the count's word: `defer_round`; but not
// after the first count's round, which checks its pieces up to the first failure
// alone: the pass of list 1 runs that round again, measuring them). The rounds are those of one count that runs them all in
// one loop, as src/tessellate/adaptive.rs does.
fn adaptive_placement(index: u32, h: Hodograph, tau: f32, uniform: u32, rounds: Rounds, out: ptr<function, Words>) -> u32 {
    let first = rounds.first;
    let last = rounds.last;
    let deferring = !rounds.resume && last == 0u;
    var table: array<f32, 33>;
    // After a failure at N pieces, the next placement has at least N (a second
    // failure at N: N + max(1, N/GROWTH)).
    var least = 1u;
    var resumed = 0u;
    if !rounds.resume {
        let root = 1.0 / sqrt(tau);
        // The density at the BINS + 1 sample points, summed into the table as an
        // upper sum (src/tessellate/adaptive.rs, "Placement"), in straight-line
        // code: each sample's t is a constant and each T[i] written at a constant
        // index once inlined (as a loop, the samples took lavapipe a sixth more of
        // the count).
        var at = sample(h, 0.0, root);
        at = add_sample(&table, h, 1u, at, root);
        at = add_sample(&table, h, 2u, at, root);
        at = add_sample(&table, h, 3u, at, root);
        at = add_sample(&table, h, 4u, at, root);
        at = add_sample(&table, h, 5u, at, root);
        at = add_sample(&table, h, 6u, at, root);
        at = add_sample(&table, h, 7u, at, root);
        at = add_sample(&table, h, 8u, at, root);
        at = add_sample(&table, h, 9u, at, root);
        at = add_sample(&table, h, 10u, at, root);
        at = add_sample(&table, h, 11u, at, root);
        at = add_sample(&table, h, 12u, at, root);
        at = add_sample(&table, h, 13u, at, root);
        at = add_sample(&table, h, 14u, at, root);
        at = add_sample(&table, h, 15u, at, root);
        at = add_sample(&table, h, 16u, at, root);
        at = add_sample(&table, h, 17u, at, root);
        at = add_sample(&table, h, 18u, at, root);
        at = add_sample(&table, h, 19u, at, root);
        at = add_sample(&table, h, 20u, at, root);
        at = add_sample(&table, h, 21u, at, root);
        at = add_sample(&table, h, 22u, at, root);
        at = add_sample(&table, h, 23u, at, root);
        at = add_sample(&table, h, 24u, at, root);
        at = add_sample(&table, h, 25u, at, root);
        at = add_sample(&table, h, 26u, at, root);
        at = add_sample(&table, h, 27u, at, root);
        at = add_sample(&table, h, 28u, at, root);
        at = add_sample(&table, h, 29u, at, root);
        at = add_sample(&table, h, 30u, at, root);
        at = add_sample(&table, h, 31u, at, root);
        at = add_sample(&table, h, 32u, at, root);
        if !is_finite(table[BINS]) {
            return 0u;
        }
    } else {
        // The state round first − 1 stored (`defer_round`).
        resumed = counts[index];
        least = resumed >> 16u;
    }
    for (var round = first; round <= last && round < ROUNDS; round += 1u) {
        var pieces: u32;
        var w: Words;
        if rounds.resume && round == first {
            pieces = resumed & 0xffffu;
            w = stored_placement(index);
        } else {
            let bias = select(1.0, BIAS, round == 0u);
            let want = max(ceil(table[BINS] * bias), f32(least));
            if !(want < f32(uniform)) {
                return 0u;
            }
            pieces = u32(want);
            w = quantize(&table);
        }
        var all = true;
        var a = 0u;
        var bin = 0u;
        var k = 1u;
        // Each breakpoint is kept as it is checked, for a placement of few pieces
        // (written as its breakpoints: LISTED).
        let listed = pieces <= LISTED;
        let none = vec4<u32>(0u);
        var breakpoints = Words(none, none, none, none);
        if deferring {
            // Check every piece, stopping at the first that fails.
            for (; k <= pieces && all; k += 1u) {
                let b = placed_parameter(w, k, pieces, &bin);
                all = piece_ratio(h, a, b, tau) <= 1.0;
                breakpoints = with_word(breakpoints, k - 1u, b, listed && k < pieces);
                a = b;
            }
            // Passed only if every piece was checked (a loop cut short is a
            // failure).
            if all && k == pieces + 1u {
                *out = finished(w, breakpoints, listed);
                return pieces;
            }
            return DEFERRED;
        }
        // Check every piece and measure its mass (the pieces it would need:
        // `piece_mass`) into the next table, in one pass: each ratio
        // computed once (the same values as a check that stops at the first
        // failure and a measuring pass after it).
        var bins: array<f32, 32>;
        for (; k <= pieces; k += 1u) {
            let b = placed_parameter(w, k, pieces, &bin);
            let ratio = piece_ratio(h, a, b, tau);
            all = all && ratio <= 1.0;
            spread(&bins, a, b, piece_mass(h, a, b, tau, ratio));
            breakpoints = with_word(breakpoints, k - 1u, b, listed && k < pieces);
            a = b;
        }
        // Passed only if every piece was checked (a loop cut short is a failure).
        if all && k == pieces + 1u {
            *out = finished(w, breakpoints, listed);
            return pieces;
        }
        least = select(pieces, pieces + max(pieces / GROWTH, 1u), least == pieces);
        // (Straight-line code: the tables at constant indices.)
        table[0] = 0.0;
        table[1] = table[0] + bins[0];
        table[2] = table[1] + bins[1];
        table[3] = table[2] + bins[2];
        table[4] = table[3] + bins[3];
        table[5] = table[4] + bins[4];
        table[6] = table[5] + bins[5];
        table[7] = table[6] + bins[6];
        table[8] = table[7] + bins[7];
        table[9] = table[8] + bins[8];
        table[10] = table[9] + bins[9];
        table[11] = table[10] + bins[10];
        table[12] = table[11] + bins[11];
        table[13] = table[12] + bins[12];
        table[14] = table[13] + bins[13];
        table[15] = table[14] + bins[14];
        table[16] = table[15] + bins[15];
        table[17] = table[16] + bins[16];
        table[18] = table[17] + bins[17];
        table[19] = table[18] + bins[18];
        table[20] = table[19] + bins[19];
        table[21] = table[20] + bins[20];
        table[22] = table[21] + bins[21];
        table[23] = table[22] + bins[22];
        table[24] = table[23] + bins[23];
        table[25] = table[24] + bins[24];
        table[26] = table[25] + bins[25];
        table[27] = table[26] + bins[26];
        table[28] = table[27] + bins[27];
        table[29] = table[28] + bins[28];
        table[30] = table[29] + bins[29];
        table[31] = table[30] + bins[30];
        table[32] = table[31] + bins[31];
        if !is_finite(table[BINS]) {
            return 0u;
        }
        if round == last && round + 1u < ROUNDS {
            return defer_round(index, &table, least, uniform, out);
        }
    }
    return 0u;
}
