// Adaptive mode's placement (src/tessellate/adaptive.rs `Placement`: the same
// integers, which the CPU reaches by exact integer steps): a segment's cumulative
// mass table T[1..32] as u16 halves in 16 words (T[0] = 0, T[32] = MASS), the last
// half 0; all ones: uniform pieces; for a few pieces, their breakpoints (LISTED).
// The breakpoints come from the table as exact integers (the quotients estimated
// in f32 and corrected by their remainders: `corrected`), so the count (which
// checks them), the emit (which writes them) and the CPU agree exactly.

const BINS: u32 = 32u;
const MASS: u32 = 65534u;
// A bin's width in 2^-24 units.
const BIN: u32 = 524288u;
const PLACEMENT_WORDS: u32 = 16u;
// A placement of at most LISTED pieces is written as its breakpoints instead:
// words 0 .. pieces − 2 hold breakpoints 1 .. pieces − 1 (2^-24 units), word 15
// is 0 (placed, not uniform). The count computes each breakpoint from the table
// as it checks it and stores it there, so that the emit loads each vertex's
// parameter, the same integer, instead of searching the table for it (on
// lavapipe, 1M cubics at 0.25: the emit's 252 ms took 138). Overridable, at most
// 16, for the tests: 0 writes every placement as its table (the same vertices).
override LISTED: u32 = 16u;

// A placement's 16 words in four vectors, for the bin searches: a function-local
// array indexed at run time lavapipe keeps in memory (through one, adaptive mode's
// emit took 8–9 % longer and its count 6–7 %).
struct Words {
    a: vec4<u32>,
    b: vec4<u32>,
    c: vec4<u32>,
    d: vec4<u32>,
}

// T[i], 0 ≤ i ≤ BINS.
fn placement_mass(w: Words, i: u32) -> u32 {
    if i == 0u {
        return 0u;
    }
    if i >= BINS {
        return MASS;
    }
    let j = (i - 1u) / 2u;
    let v = select(select(w.a, w.b, j >= 4u), select(w.c, w.d, j >= 12u), j >= 8u);
    return (v[j % 4u] >> (16u * ((i - 1u) % 2u))) & 0xffffu;
}

// floor(x / w) from q, within one of it, and r = x − q·w computed modulo 2^32
// (exact as an i32: it lies in [−w, 2w), w < 2^30).
//
// The quotients below are estimated in f32 and corrected so, in place of integer
// division: a vector of u32 divisions is eight scalar ones on a CPU (lavapipe;
// about 5 % of adaptive mode's emit on 1M cubics). The estimates' errors: f32
// conversions of values below 2^27 (relative 2^-24 each) and a division (2.5 ulp
// in Vulkan, also as a reciprocal and a product), under 2^-20 in all relative to
// quotients below 2^19: less than one unit, so floor(estimate) is within one of
// the floor.
fn corrected(q: u32, r: i32, w: u32) -> u32 {
    return q - select(0u, 1u, r < 0) + select(0u, 1u, r >= i32(w));
}

// floor(d·BIN / w) for d < w ≤ 2^16 (d·BIN, below 2^35, and q·w taken modulo
// 2^32: their difference, the remainder, is exact).
fn placement_within(d: u32, w: u32) -> u32 {
    let q = u32(f32(d) / f32(w) * f32(BIN));
    return corrected(q, bitcast<i32>((d << 19u) - q * w), w);
}

// floor((2k·MASS + pieces) / (2·pieces)) = round(k·MASS / pieces), halves up, for
// k ≤ pieces ≤ 512.
fn placement_mass_of(k: u32, pieces: u32) -> u32 {
    let x = 2u * k * MASS + pieces;
    let w = 2u * pieces;
    let q = u32(f32(x) / f32(w));
    return corrected(q, bitcast<i32>(x - q * w), w);
}

// round(k·2^24 / pieces) (halves up) for k ≤ pieces ≤ 2^24, by long division:
// the uniform parameters (exact mode's).
fn uniform_parameter(k: u32, pieces: u32) -> u32 {
    if k >= pieces {
        return 16777216u;
    }
    var q = 0u;
    var r = k;
    for (var i = 0u; i < 24u; i += 1u) {
        r = r << 1u;
        q = q << 1u;
        if r >= pieces {
            r -= pieces;
            q |= 1u;
        }
    }
    return q + select(0u, 1u, 2u * r >= pieces);
}

// Breakpoint k of `pieces` (2^-24 units) of a placed (non-uniform) segment, the
// bin search starting at *bin (a bin at or before k's) and left at k's.
fn placed_parameter(words: Words, k: u32, pieces: u32, bin: ptr<function, u32>) -> u32 {
    if k >= pieces {
        return 16777216u;
    }
    if k == 0u {
        return 0u;
    }
    let y = placement_mass_of(k, pieces);
    // (The bounds carried along the search: each mass read once.)
    var i = *bin;
    var lo = placement_mass(words, i);
    var hi = placement_mass(words, i + 1u);
    while i + 1u < BINS && hi <= y {
        i += 1u;
        lo = hi;
        hi = placement_mass(words, i + 1u);
    }
    *bin = i;
    return i * BIN + placement_within(y - lo, hi - lo);
}
