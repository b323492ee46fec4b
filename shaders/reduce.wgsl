// Device reductions of a computed sweep chunk: the statistics of crate::sweep::reduce (min with the argmin of the
// smallest cell index, max over finite values, valid and non-finite counts, the exact sum behind the mean and the
// count of cells ≤ 1.2·min), so that the host reads O(1) words per statistic and chunk instead of every cell.
// Appended to shaders/sweep.wgsl (it reads that kernel's `out`); the host side is src/gpu/reduce.rs, the
// constants RED_BLOCK, RED_REC and SUM_HALVES come from the header that src/gpu/sweep.rs writes.
//
// Three entry points, dispatched after the sweep in one submission:
//   reduce_blocks (RED_BLOCK cells × one statistic per workgroup) → one record per block in `blocks`;
//   reduce_totals (one workgroup per statistic) → one record per statistic in `totals`;
//   reduce_within (as reduce_blocks) → adds the cells with 5v ≤ 6·min, exactly, to the record's within word.
// A record (RED_REC words): 0 min (f32 bits; +inf: no finite value), 1 argmin (cell index in the chunk,
// 0xffffffff: none), 2 max (f32 bits, −inf: none), 3 valid, 4 non-finite (+inf), 5 within, 6 negative values
// (none for norms; the host refuses a chunk with one), 7 … 7 + SUM_HALVES − 1 the exact sum of the finite values
// in units of 2⁻¹⁴⁹ as 16-bit digits, least significant first (the top digit takes the carries).
//
// Statistic s is (point, branch, measure) = (s / 10, (s / 5) % 2, s % 5), as crate::sweep::SweepResult::stat.

struct Red {
    cells: u32,
    points: u32,
    blocks: u32,
    inf_bits: u32,
    // 1: `out` holds compacted columns (shaders/compact.wgsl: column i is the cell list[i], the chunk's cells of
    // 𝒜 in ascending order, counts[blocks of CMP_BLOCK] of them): only those columns are reduced, and an argmin
    // is the cell list[i] (ascending, so ties still go to the smallest cell)
    compacted: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(3) var<uniform> R: Red;
@group(0) @binding(4) var<storage, read_write> blocks: array<u32>;
@group(0) @binding(5) var<storage, read_write> totals: array<atomic<u32>>;

var<workgroup> w_sum: array<atomic<u32>, SUM_HALVES>;
// each invocation's own digits of the exact sum (row lid), added up column by column at the end: plain stores,
// no atomics (lavapipe runs an atomic per lane)
var<workgroup> w_rows: array<u32, SUM_ROWS>;
var<workgroup> w_min: array<f32, WG>;
var<workgroup> w_arg: array<u32, WG>;
var<workgroup> w_max: array<f32, WG>;
var<workgroup> w_cnt: array<vec3<u32>, WG>;

// the columns to reduce: every cell of the chunk, or its listed cells of 𝒜
fn red_columns() -> u32 {
    if (R.compacted != 0u) {
        return counts[(R.cells + CMP_BLOCK - 1u) / CMP_BLOCK];
    }
    return R.cells;
}

// the cell of column i
fn red_cell(i: u32) -> u32 {
    if (R.compacted != 0u && i != 0xffffffffu) {
        return list[i];
    }
    return i;
}

// the field of statistic s (crate::spec::Layout::measure)
fn stat_field(s: u32) -> u32 {
    let p = s / (2u * N_MEASURES);
    let b = (s / N_MEASURES) % 2u;
    let m = s % N_MEASURES;
    return (b * R.points + p) * N_MEASURES + m;
}

fn is_nan_bits(bits: u32) -> bool {
    return (bits & 0x7fffffffu) > 0x7f800000u;
}

// An invocation's part of the exact sum: a 64-bit integer (hi:lo) in units of 2^(base − 149), base set by its
// first value (12 bits below it), in registers. A finite value ≥ 0 is its 24-bit significand at bit
// pos = max(e, 1) − 1 in units of 2⁻¹⁴⁹ (crate::sweep::exact); one with base ≤ pos < base + 24 is added exactly
// (RED_BLOCK / WG values of < 2⁴⁸ stay below 2⁶⁴). A value outside that window sets `spill`, and the invocation
// then sums its values again into its row of w_rows as 16-bit digits (a loop that lanes without a spill skip, so
// the common path has no indexed memory access).
struct Digits {
    base: u32,
    spill: bool,
    lo: u32,
    hi: u32,
}

struct Pieces {
    h: u32,
    lo: u32,
    mid: u32,
    hi: u32,
}

fn pieces(bits: u32) -> Pieces {
    let e = (bits >> 23u) & 0xffu;
    let sig = select(bits & 0x7fffffu, (bits & 0x7fffffu) | 0x800000u, e > 0u);
    let pos = max(e, 1u) - 1u;
    let o = pos % 16u;
    return Pieces(pos / 16u, (sig << o) & 0xffffu, (sig >> (16u - o)) & 0xffffu,
                  select(0u, sig >> ((32u - o) & 31u), o > 8u));
}

fn sum_add(acc: ptr<function, Digits>, bits: u32, finite: bool) {
    let e = (bits >> 23u) & 0xffu;
    let sig = select(bits & 0x7fffffu, (bits & 0x7fffffu) | 0x800000u, e > 0u);
    let pos = max(e, 1u) - 1u;
    if (finite && (*acc).base == 0xffffffffu) {
        (*acc).base = max(pos, 12u) - 12u;
    }
    let s = pos - (*acc).base;
    let inside = s < 24u && finite;
    (*acc).spill = (*acc).spill || (finite && s >= 24u);
    let sh = select(0u, s, inside);
    let add_lo = select(0u, sig << sh, inside);
    let add_hi = select(0u, sig >> ((32u - sh) & 31u), inside && sh > 0u);
    let lo = (*acc).lo + add_lo;
    (*acc).hi += add_hi + select(0u, 1u, lo < add_lo);
    (*acc).lo = lo;
}

// moves the window's integer into the invocation's row as 16-bit digits from digit base / 16 (base ≤ 241: the
// five digits end at 19), or, after a spill, sums the invocation's finite values (cells lo + lid, lo + lid + WG,
// … below hi of field `base_f`) into the row
fn sum_flush(acc: Digits, lid: u32, base_f: u32, lo: u32, hi: u32) {
    let row = lid * SUM_HALVES;
    for (var c = lo + lid; acc.spill && c < hi; c += WG) {
        let bits = bitcast<u32>(out[base_f + c]);
        if (is_nan_bits(bits) || bits == R.inf_bits || (bits >> 31u) == 1u) {
            continue;
        }
        let p = pieces(bits);
        w_rows[row + p.h] += p.lo;
        w_rows[row + p.h + 1u] += p.mid;
        w_rows[row + p.h + 2u] += p.hi;
    }
    if (acc.spill || acc.base == 0xffffffffu) {
        return;
    }
    let o = acc.base % 16u;
    let w0 = acc.lo << o;
    let w1 = (acc.hi << o) | select(0u, acc.lo >> ((32u - o) & 31u), o > 0u);
    let w2 = select(0u, acc.hi >> ((32u - o) & 31u), o > 0u);
    let r = row + acc.base / 16u;
    w_rows[r] += w0 & 0xffffu;
    w_rows[r + 1u] += w0 >> 16u;
    w_rows[r + 2u] += w1 & 0xffffu;
    w_rows[r + 3u] += w1 >> 16u;
    w_rows[r + 4u] += w2;
}

// the workgroup's (min, argmin) with ties to the smaller index, max and counts, into slot 0: folded by
// invocation 0 alone, in lane order, after the one barrier the caller has passed (lavapipe runs a workgroup's
// SIMD vectors as coroutines switched at every barrier, and a tree's six barriers cost more than this loop)
fn fold_lanes() {
    var mn = w_min[0];
    var arg = w_arg[0];
    var mx = w_max[0];
    var cnt = w_cnt[0];
    for (var l = 1u; l < WG; l++) {
        let m = w_min[l];
        let a = w_arg[l];
        if (m < mn || (m == mn && a < arg)) {
            mn = m;
            arg = a;
        }
        mx = max(mx, w_max[l]);
        cnt += w_cnt[l];
    }
    w_min[0] = mn;
    w_arg[0] = arg;
    w_max[0] = mx;
    w_cnt[0] = cnt;
}

@compute @workgroup_size(WG)
fn reduce_blocks(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let blk = wid.x;
    let s = wid.y;
    for (var k = 0u; k < SUM_HALVES; k++) {
        w_rows[lid * SUM_HALVES + k] = 0u;
    }
    let inf = bitcast<f32>(R.inf_bits);
    let base = stat_field(s) * R.cells;
    let lo = blk * RED_BLOCK;
    let hi = min(red_columns(), lo + RED_BLOCK);
    var mn = inf;
    var arg = 0xffffffffu;
    var mx = -inf;
    var cnt = vec3<u32>(0u, 0u, 0u);
    var acc = Digits(0xffffffffu, false, 0u, 0u);
    // branch-free: lavapipe runs a `continue` as masks over the whole loop, which cost more than the selects
    for (var c = lo + lid; c < hi; c += WG) {
        let v = out[base + c];
        let bits = bitcast<u32>(v);
        let nan = is_nan_bits(bits);
        let pinf = bits == R.inf_bits;
        let neg = !nan && (bits >> 31u) == 1u && (bits & 0x7fffffffu) != 0u;
        let finite = !(nan || pinf || neg);
        cnt += vec3<u32>(select(0u, 1u, !nan), select(0u, 1u, pinf), select(0u, 1u, neg));
        sum_add(&acc, bits, finite);
        mx = select(mx, max(mx, v), finite);
        let lower = finite && v < mn;
        mn = select(mn, v, lower);
        arg = select(arg, c, lower);
    }
    sum_flush(acc, lid, base, lo, hi);
    w_min[lid] = mn;
    w_arg[lid] = arg;
    w_max[lid] = mx;
    w_cnt[lid] = cnt;
    workgroupBarrier();
    // the rows' digits added column by column (below 2¹⁶ · RED_BLOCK: no overflow), beside the fold
    if (lid < SUM_HALVES) {
        var t = 0u;
        for (var row = 0u; row < WG; row++) {
            t += w_rows[row * SUM_HALVES + lid];
        }
        atomicStore(&w_sum[lid], t);
    }
    if (lid == 0u) {
        fold_lanes();
    }
    workgroupBarrier();
    if (lid == 0u) {
        let r = (s * R.blocks + blk) * RED_REC;
        blocks[r] = bitcast<u32>(w_min[0]);
        blocks[r + 1u] = red_cell(w_arg[0]);
        blocks[r + 2u] = bitcast<u32>(w_max[0]);
        blocks[r + 3u] = w_cnt[0].x;
        blocks[r + 4u] = w_cnt[0].y;
        blocks[r + 5u] = 0u;
        blocks[r + 6u] = w_cnt[0].z;
        // normalise to 16-bit digits (a block's digits stay below 2¹⁶ · RED_BLOCK before this)
        var carry = 0u;
        for (var k = 0u; k < SUM_HALVES; k++) {
            let t = atomicLoad(&w_sum[k]) + carry;
            blocks[r + 7u + k] = t & 0xffffu;
            carry = t >> 16u;
        }
    }
}

@compute @workgroup_size(WG)
fn reduce_totals(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let s = wid.y;
    if (lid < SUM_HALVES) {
        atomicStore(&w_sum[lid], 0u);
    }
    workgroupBarrier();
    let inf = bitcast<f32>(R.inf_bits);
    var mn = inf;
    var arg = 0xffffffffu;
    var mx = -inf;
    var cnt = vec3<u32>(0u, 0u, 0u);
    var h: array<u32, SUM_HALVES>;
    // a compacted chunk's blocks past its listed cells were not dispatched (src/gpu/reduce.rs, dispatch_blocks)
    let nb = (red_columns() + RED_BLOCK - 1u) / RED_BLOCK;
    for (var b = lid; b < nb; b += WG) {
        let r = (s * R.blocks + b) * RED_REC;
        let bm = bitcast<f32>(blocks[r]);
        let ba = blocks[r + 1u];
        if (bm < mn || (bm == mn && ba < arg)) {
            mn = bm;
            arg = ba;
        }
        mx = max(mx, bitcast<f32>(blocks[r + 2u]));
        cnt += vec3<u32>(blocks[r + 3u], blocks[r + 4u], blocks[r + 6u]);
        for (var k = 0u; k < SUM_HALVES; k++) {
            h[k] += blocks[r + 7u + k];
        }
    }
    for (var k = 0u; k < SUM_HALVES; k++) {
        if (h[k] != 0u) {
            atomicAdd(&w_sum[k], h[k]);
        }
    }
    w_min[lid] = mn;
    w_arg[lid] = arg;
    w_max[lid] = mx;
    w_cnt[lid] = cnt;
    workgroupBarrier();
    if (lid == 0u) {
        fold_lanes();
        let r = s * RED_REC;
        atomicStore(&totals[r], bitcast<u32>(w_min[0]));
        atomicStore(&totals[r + 1u], w_arg[0]);
        atomicStore(&totals[r + 2u], bitcast<u32>(w_max[0]));
        atomicStore(&totals[r + 3u], w_cnt[0].x);
        atomicStore(&totals[r + 4u], w_cnt[0].y);
        atomicStore(&totals[r + 5u], 0u);
        atomicStore(&totals[r + 6u], w_cnt[0].z);
        var carry = 0u;
        for (var k = 0u; k < SUM_HALVES; k++) {
            let t = atomicLoad(&w_sum[k]) + carry;
            if (k + 1u == SUM_HALVES) {
                atomicStore(&totals[r + 7u + k], t);
            } else {
                atomicStore(&totals[r + 7u + k], t & 0xffffu);
            }
            carry = t >> 16u;
        }
    }
}

// v ≤ 1.2·m as the host decides it, (v as f64) ≤ 1.2 (m as f64): for finite f32 values that is exactly 5v ≤ 6m
// (no f32 lies strictly between 1.2·m and its f64 rounding), compared here on the integer significands; NaN
// never, and every non-NaN value when m = +inf (no finite value)
fn within_1_2(v: f32, m: f32) -> bool {
    let vb = bitcast<u32>(v);
    let mb = bitcast<u32>(m);
    if (is_nan_bits(vb)) {
        return false;
    }
    if (mb == R.inf_bits) {
        return true;
    }
    if (vb == R.inf_bits) {
        return false;
    }
    let ve = (vb >> 23u) & 0xffu;
    let me = (mb >> 23u) & 0xffu;
    let a = 5u * select(vb & 0x7fffffu, (vb & 0x7fffffu) | 0x800000u, ve > 0u);
    let b = 6u * select(mb & 0x7fffffu, (mb & 0x7fffffu) | 0x800000u, me > 0u);
    let ve1 = max(ve, 1u);
    let me1 = max(me, 1u);
    if (ve1 > me1) {
        // v is normal, a ≥ 5·2²³: past a shift of 4 it exceeds b < 6·2²⁴
        let d = ve1 - me1;
        return d <= 4u && (a << d) <= b;
    }
    let d = me1 - ve1;
    // m is normal when d > 0, b ≥ 6·2²³: past a shift of 4 it exceeds a < 5·2²⁴
    return d > 4u || a <= (b << d);
}

// One global atomic per invocation with cells to count (integer additions in any order: deterministic); no
// barrier (see fold_lanes). A block whose own minimum (its record from reduce_blocks, still in `blocks`) is not
// within 1.2·min and that holds no negative value has no cell within: v ≤ 1.2·m is monotone in v, +inf and NaN
// never count unless m = +inf, which the block minimum +inf then passes. The whole workgroup skips it, so on a
// smooth field only the blocks near the minimum are read again.
@compute @workgroup_size(WG)
fn reduce_within(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let blk = wid.x;
    let s = wid.y;
    let m = bitcast<f32>(atomicLoad(&totals[s * RED_REC]));
    let rec = (s * R.blocks + blk) * RED_REC;
    if (!within_1_2(bitcast<f32>(blocks[rec]), m) && blocks[rec + 6u] == 0u) {
        return;
    }
    let base = stat_field(s) * R.cells;
    let lo = blk * RED_BLOCK;
    let hi = min(red_columns(), lo + RED_BLOCK);
    var n = 0u;
    for (var c = lo + lid; c < hi; c += WG) {
        if (within_1_2(out[base + c], m)) {
            n += 1u;
        }
    }
    if (n > 0u) {
        atomicAdd(&totals[s * RED_REC + 5u], n);
    }
}
