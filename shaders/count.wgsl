// Count pass: one invocation per segment computes the power coefficients
// C = G·M, the bound on max|Q''|, the level and the vertex count
// (DESIGN.md §5).

struct Status {
    // written by the scan pass
    total: u32,
    // least index of a segment that needs more than max_level (0xffffffff: none)
    first_exceeding: atomic<u32>,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> segments: array<Segment>;
@group(0) @binding(2) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> coefficients: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> counts: array<u32>;
@group(0) @binding(5) var<storage, read_write> levels: array<u32>;
@group(0) @binding(6) var<storage, read_write> status: Status;

// C(n, k) for n, k < 8.
const BINOMIAL = array<array<f32, 8>, 8>(
    array<f32, 8>(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    array<f32, 8>(1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    array<f32, 8>(1.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    array<f32, 8>(1.0, 3.0, 3.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    array<f32, 8>(1.0, 4.0, 6.0, 4.0, 1.0, 0.0, 0.0, 0.0),
    array<f32, 8>(1.0, 5.0, 10.0, 10.0, 5.0, 1.0, 0.0, 0.0),
    array<f32, 8>(1.0, 6.0, 15.0, 20.0, 15.0, 6.0, 1.0, 0.0),
    array<f32, 8>(1.0, 7.0, 21.0, 35.0, 35.0, 21.0, 7.0, 1.0),
);

// The cubic basis matrices as WGSL matrices. WGSL is column-major and
// `G * M` takes column j of the product as Σ_i G_i·M[i][j], so each matrix is
// written by its columns (column j holds the coefficients of t^(3−j) of the four
// basis functions). M_B is symmetric; M_H's rows are h1..h4 of DESIGN.md §2.
const BEZIER_BASIS = mat4x4<f32>(
    vec4<f32>(-1.0, 3.0, -3.0, 1.0),
    vec4<f32>(3.0, -6.0, 3.0, 0.0),
    vec4<f32>(-3.0, 3.0, 0.0, 0.0),
    vec4<f32>(1.0, 0.0, 0.0, 0.0),
);
const HERMITE_BASIS = mat4x4<f32>(
    vec4<f32>(2.0, -2.0, 1.0, 1.0),
    vec4<f32>(-3.0, 3.0, -2.0, -1.0),
    vec4<f32>(0.0, 0.0, 1.0, 0.0),
    vec4<f32>(1.0, 0.0, 0.0, 0.0),
);

// 2^e exactly, for 0 ≤ e ≤ 127 (built from the exponent bits: WGSL's exp2 is
// not required to be exact).
fn pow2(e: u32) -> f32 {
    return bitcast<f32>((127u + e) << 23u);
}

// The least L ≥ 0 with 4^L ≥ r, compared against exact powers of two.
fn level_for(r: f32) -> u32 {
    if !(r > 1.0) {
        return 0u;
    }
    if r > pow2(120u) {
        return 64u;
    }
    var level = u32(max(ceil(0.5 * log2(r)), 0.0));
    while pow2(2u * level) < r {
        level += 1u;
    }
    while level > 0u && pow2(2u * (level - 1u)) >= r {
        level -= 1u;
    }
    return level;
}

// The least N ≥ 1 with N² ≥ r.
fn pieces_for(r: f32) -> u32 {
    if !(r > 1.0) {
        return 1u;
    }
    var n = u32(ceil(sqrt(r)));
    while f32(n) * f32(n) < r {
        n += 1u;
    }
    while n > 1u && f32(n - 1u) * f32(n - 1u) >= r {
        n -= 1u;
    }
    return n;
}

@compute @workgroup_size(64)
fn count(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let index = linear_index(gid, groups);
    if index >= params.segment_count {
        return;
    }
    let segment = segments[index];
    let n = segment.info & 0xffu;
    let base = segment.first_point;
    var g: array<vec3<f32>, 8>;
    // C = G·M: c[j] multiplies t^(n−j).
    var c: array<vec3<f32>, 8>;
    if n == 3u {
        // Cubics (Bézier or Hermite), the common case: the 4×4 matrix product itself.
        let geometry = mat4x4<f32>(points[base], points[base + 1u], points[base + 2u], points[base + 3u]);
        var m = BEZIER_BASIS;
        if (segment.info & HERMITE_KIND) != 0u {
            m = HERMITE_BASIS;
        }
        let power = geometry * m;
        for (var j = 0u; j < 4u; j += 1u) {
            c[j] = power[j].xyz;
        }
    } else if n == 2u {
        g[0] = points[base].xyz;
        g[1] = points[base + 1u].xyz;
        g[2] = points[base + 2u].xyz;
        // M_2 = [[1, −2, 1], [−2, 2, 0], [1, 0, 0]]
        c[0] = g[0] - 2.0 * g[1] + g[2];
        c[1] = -2.0 * g[0] + 2.0 * g[1];
        c[2] = g[0];
    } else if n == 1u {
        g[0] = points[base].xyz;
        g[1] = points[base + 1u].xyz;
        c[0] = g[1] - g[0];
        c[1] = g[0];
    } else {
        // Degree 4–7: G·M_n factored, M_n[i][n−p] = C(n,p)·(−1)^(p−i)·C(p,i), so the
        // coefficient of t^p is C(n,p)·Δ^p P0 (forward differences).
        var d: array<vec3<f32>, 8>;
        for (var i = 0u; i <= n; i += 1u) {
            g[i] = points[base + i].xyz;
            d[i] = g[i];
        }
        var binomial = BINOMIAL;
        for (var p = 0u; p <= n; p += 1u) {
            c[n - p] = binomial[n][p] * d[0];
            for (var i = 0u; i + p < n; i += 1u) {
                d[i] = d[i + 1u] - d[i];
            }
        }
    }
    for (var j = 0u; j <= n; j += 1u) {
        coefficients[base + j] = vec4<f32>(c[j], 0.0);
    }

    // max|Q''| on [0,1]: exact from the power form up to degree 3
    // (Q'' = 6a t + 2b is linear), the second-difference bound above.
    var m2 = 0.0;
    if n <= 3u {
        var a = vec3<f32>(0.0);
        var b = vec3<f32>(0.0);
        if n == 3u {
            a = c[0];
            b = c[1];
        } else if n == 2u {
            b = c[0];
        }
        m2 = max(length(2.0 * b), length(6.0 * a + 2.0 * b));
    } else {
        var d = 0.0;
        for (var i = 0u; i + 2u <= n; i += 1u) {
            d = max(d, length(g[i] - 2.0 * g[i + 1u] + g[i + 2u]));
        }
        m2 = f32(n * (n - 1u)) * d;
    }

    let r = m2 / (8.0 * params.tolerance);
    let level = level_for(r);
    levels[index] = level;
    var vertices = 0u;
    if params.mode == 0u {
        if level <= params.max_level {
            vertices = (1u << level) + 1u;
        }
    } else {
        let limit = pow2(2u * params.max_level);
        if r <= limit {
            let pieces = pieces_for(r);
            if pieces <= (1u << params.max_level) {
                vertices = pieces + 1u;
            }
        }
    }
    if vertices == 0u {
        atomicMin(&status.first_exceeding, index);
    }
    counts[index] = vertices;
}
