// Stream compaction of a sweep chunk: only the cells of 𝒜 are evaluated. Appended to shaders/sweep.wgsl (it
// uses that kernel's `P`, `out`, `closure`, `write_outside` and `evaluate`); the host side is src/gpu/compact.rs.
//
// Five entry points, dispatched in this order in the chunk's submission (instead of sweep.wgsl's `main`):
//   compact_mark    one invocation per cell: the closure alone (the free joints' kinematics and the two-link
//                   cosine, |c| ≤ 1) into `flags[cell]`; a cell outside 𝒜 gets its outside values in `out` here
//                   (the very stores `main` makes for it), unless the output is compacted (below);
//   compact_count   one invocation per block of CMP_BLOCK cells: the block's cells in 𝒜 into `counts[block]`;
//   compact_scan    one workgroup: `counts` becomes the exclusive prefix sum of the block counts, the total goes
//                   to `counts[blocks]` and the workgroups of the measures pass and of the reductions to `args`
//                   (indirect dispatches: the host never waits for the count);
//   compact_scatter one invocation per block: the block's cells in 𝒜, in order, to `list` from the block's
//                   prefix on, so the list is in ascending cell order whatever the scheduling (deterministic);
//   compact_measure one invocation per listed cell: `evaluate` (the function `main` calls) for cell list[i].
// With P.compact_out = 0 (field files are written) `evaluate` writes cell list[i]'s fields at its own column,
// where `main` would have: the fields are the same bytes as without compaction, and the reductions and readback
// that follow are unchanged. With P.compact_out = 1 (no field files) it writes them at column i: the first
// counts[blocks] columns of each field hold the cells of 𝒜 in order, the reductions read those alone
// (shaders/reduce.wgsl, `Red.compacted`), and the host scatters them to their cells only if it reads the fields.
//
// No pass over cells has a workgroup barrier: lavapipe runs a workgroup with barriers as coroutines switched at
// every barrier, which cost more than the whole measures pass (measured: a per-workgroup scan made the sweep
// slower than evaluating every cell). Blocks are counted and scattered by one invocation each instead.

@group(0) @binding(6) var<storage, read_write> flags: array<u32>;
@group(0) @binding(7) var<storage, read_write> counts: array<u32>;
@group(0) @binding(8) var<storage, read_write> list: array<u32>;
@group(0) @binding(9) var<storage, read_write> args: array<u32>;

var<workgroup> c_part: array<u32, WG>;

// Exclusive prefix sum of c_part over the workgroup (Hillis–Steele, then shifted); returns this invocation's
// exclusive prefix. Called in uniform control flow, by the scan's single workgroup alone: barriers are dear on a
// CPU adapter (lavapipe switches between the workgroup's SIMD vectors at each one), so the passes over cells
// have none.
fn workgroup_exclusive(lid: u32, v: u32) -> u32 {
    c_part[lid] = v;
    workgroupBarrier();
    for (var d = 1u; d < WG; d = d * 2u) {
        var add = 0u;
        if (lid >= d) {
            add = c_part[lid - d];
        }
        workgroupBarrier();
        c_part[lid] += add;
        workgroupBarrier();
    }
    return c_part[lid] - v;
}

@compute @workgroup_size(WG)
fn compact_mark(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let cell = gid.x + gid.y * nwg.x * WG;
    if (cell >= P.chunk_cells) {
        return;
    }
    let cl = closure(cell);
    if (cl.valid) {
        flags[cell] = 1u;
    } else {
        flags[cell] = 0u;
        // compacted output: the columns past the listed cells are never read as cells
        if (P.compact_out == 0u) {
            write_outside(cell, 0u);
            write_outside(cell, 1u);
        }
    }
}

// the blocks of the chunk (one word of `counts` each)
fn chunk_blocks() -> u32 {
    return (P.chunk_cells + CMP_BLOCK - 1u) / CMP_BLOCK;
}

@compute @workgroup_size(WG)
fn compact_count(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let block = gid.x + gid.y * nwg.x * WG;
    if (block >= chunk_blocks()) {
        return;
    }
    let lo = block * CMP_BLOCK;
    let hi = min(lo + CMP_BLOCK, P.chunk_cells);
    var sum = 0u;
    for (var c = lo; c < hi; c++) {
        sum += flags[c];
    }
    counts[block] = sum;
}

var<workgroup> c_total: u32;

@compute @workgroup_size(WG)
fn compact_scan(@builtin(local_invocation_id) lid: vec3<u32>) {
    let blocks = chunk_blocks();
    // invocation lid sums the contiguous segment [lo, hi) of the counts, the segments are scanned across the
    // workgroup, and each invocation then writes its segment's exclusive prefixes
    let per = (blocks + WG - 1u) / WG;
    let lo = min(lid.x * per, blocks);
    let hi = min(lo + per, blocks);
    var sum = 0u;
    for (var g = lo; g < hi; g++) {
        sum += counts[g];
    }
    var run = workgroup_exclusive(lid.x, sum);
    for (var g = lo; g < hi; g++) {
        let c = counts[g];
        counts[g] = run;
        run += c;
    }
    if (lid.x == WG - 1u) {
        c_total = run;
    }
    workgroupBarrier();
    if (lid.x == 0u) {
        let total = c_total;
        counts[blocks] = total;
        // workgroups of the measures pass, in x and y within CMP_DIM per dimension
        let need = (total + WG - 1u) / WG;
        let x = min(need, CMP_DIM);
        args[0] = x;
        args[1] = select(1u, (need + x - 1u) / max(x, 1u), need > 0u);
        args[2] = 1u;
        // the reductions of the compacted columns (shaders/reduce.wgsl): one workgroup per block of listed cells
        // and statistic, none for the empty blocks past them
        args[3] = (total + RED_BLOCK - 1u) / RED_BLOCK;
        args[4] = 2u * N_MEASURES * P.n_points;
        args[5] = 1u;
    }
}

@compute @workgroup_size(WG)
fn compact_scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let block = gid.x + gid.y * nwg.x * WG;
    if (block >= chunk_blocks()) {
        return;
    }
    let lo = block * CMP_BLOCK;
    let hi = min(lo + CMP_BLOCK, P.chunk_cells);
    var at = counts[block];
    for (var c = lo; c < hi; c++) {
        if (flags[c] != 0u) {
            list[at] = c;
            at++;
        }
    }
}

@compute @workgroup_size(WG)
fn compact_measure(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WG;
    if (i >= counts[chunk_blocks()]) {
        return;
    }
    let cell = list[i];
    var cl = closure(cell);
    // listed because its closure holds (compact_mark computed the same `valid`): saying so lets the compiler drop
    // the outside branch, which lavapipe would otherwise run masked for every cell
    cl.valid = true;
    evaluate(select(cell, i, P.compact_out != 0u), cl);
}
