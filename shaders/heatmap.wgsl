// Heatmap of a sweep field, drawn off-screen by a full-screen triangle: colormap, hatched mask outside 𝒜 and
// contour lines. Port of crate::render::heatmap::pixel; the rule is documented there. Keep HeatParams in sync
// with GpuHeatParams in src/gpu/heatmap.rs (tests/structure/gpu_layout.rs checks it).

struct HeatParams {
    ni: u32,
    nj: u32,
    width: u32,
    height: u32,
    vmin: f32,
    vmax: f32,
    log_scale: u32,
    n_levels: u32,
    levels: array<vec4<f32>, 2>,
    // packed RGBA8 colours
    mask_light: u32,
    mask_dark: u32,
    contour: u32,
    top: u32,
}

@group(0) @binding(0) var<uniform> HP: HeatParams;
@group(0) @binding(1) var<storage, read> field: array<f32>;
@group(0) @binding(2) var<storage, read> lut: array<u32, 256>;

@vertex
fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let x = f32((i << 1u) & 2u);
    let y = f32(i & 2u);
    return vec4<f32>(x * 2.0 - 1.0, y * 2.0 - 1.0, 0.0, 1.0);
}

fn unpack(c: u32) -> vec4<f32> {
    return vec4<f32>(f32(c & 255u), f32((c >> 8u) & 255u), f32((c >> 16u) & 255u), 255.0) / 255.0;
}

// NaN and +∞ by their bits (robust against drivers that assume no NaN in comparisons)
fn is_nan(x: f32) -> bool {
    let b = bitcast<u32>(x);
    return (b & 0x7f800000u) == 0x7f800000u && (b & 0x007fffffu) != 0u;
}

fn is_pos_inf(x: f32) -> bool {
    return bitcast<u32>(x) == 0x7f800000u;
}

fn at(i: u32, j: u32) -> f32 {
    return field[i * HP.nj + j];
}

fn uv(px: u32, py: u32) -> vec2<f32> {
    return vec2<f32>((f32(px) + 0.5) / f32(HP.width), 1.0 - (f32(py) + 0.5) / f32(HP.height));
}

struct Lerp {
    i0: u32,
    i1: u32,
    a: f32,
}

fn coord(t: f32, n: u32) -> Lerp {
    if (n == 1u) {
        return Lerp(0u, 0u, 0.0);
    }
    let x = clamp(t * f32(n) - 0.5, 0.0, f32(n - 1u));
    let i0 = min(u32(floor(x)), n - 2u);
    return Lerp(i0, i0 + 1u, x - f32(i0));
}

fn bilinear(p: vec2<f32>) -> f32 {
    let cu = coord(p.x, HP.ni);
    let cv = coord(p.y, HP.nj);
    let v00 = at(cu.i0, cv.i0);
    let v10 = at(cu.i1, cv.i0);
    let v01 = at(cu.i0, cv.i1);
    let v11 = at(cu.i1, cv.i1);
    return (v00 * (1.0 - cu.a) + v10 * cu.a) * (1.0 - cv.a) + (v01 * (1.0 - cu.a) + v11 * cu.a) * cv.a;
}

fn normalize_value(v: f32) -> f32 {
    if (HP.log_scale != 0u) {
        if (v <= 0.0) {
            return 0.0;
        }
        return (log(v) - log(HP.vmin)) / (log(HP.vmax) - log(HP.vmin));
    }
    return (v - HP.vmin) / (HP.vmax - HP.vmin);
}

fn crosses(g: f32, n: f32, l: f32) -> bool {
    return !is_nan(g) && !is_nan(n) && ((g - l) > 0.0) != ((n - l) > 0.0);
}

@fragment
fn fs(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let px = u32(pos.x);
    let py = u32(pos.y);
    let p = uv(px, py);
    let i = min(u32(p.x * f32(HP.ni)), HP.ni - 1u);
    let j = min(u32(p.y * f32(HP.nj)), HP.nj - 1u);
    let val = at(i, j);
    if (is_nan(val)) {
        if ((px + py) % 6u == 0u) {
            return unpack(HP.mask_dark);
        }
        return unpack(HP.mask_light);
    }
    if (HP.n_levels > 0u) {
        let g = bilinear(p);
        let has_r = px + 1u < HP.width;
        let has_d = py + 1u < HP.height;
        var nr = 0.0;
        var nd = 0.0;
        if (has_r) {
            nr = bilinear(uv(px + 1u, py));
        }
        if (has_d) {
            nd = bilinear(uv(px, py + 1u));
        }
        for (var k = 0u; k < HP.n_levels; k++) {
            let l = HP.levels[k / 4u][k % 4u];
            if ((has_r && crosses(g, nr, l)) || (has_d && crosses(g, nd, l))) {
                return unpack(HP.contour);
            }
        }
    }
    if (is_pos_inf(val)) {
        return unpack(HP.top);
    }
    var t = normalize_value(val);
    if (is_nan(t)) {
        t = 0.0;
    }
    let idx = u32(floor(clamp(t, 0.0, 1.0) * 255.0 + 0.5));
    return unpack(lut[idx]);
}
