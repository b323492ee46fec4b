// Stream compaction of a sweep chunk: only the cells of 𝒜 are evaluated. Appended to shaders/sweep.wgsl (it
// uses that kernel's `P`, `out`, `closure`, `write_outside` and `evaluate`); the host side is src/gpu/compact.rs.
//
// Four entry points, dispatched in this order in the chunk's submission (instead of sweep.wgsl's `main`):
//   compact_mark    one invocation per cell: the closure alone (the free joints' kinematics and the two-link
//                   cosine, |c| ≤ 1); a cell outside 𝒜 gets its outside values in `out` here (the very stores
//                   `main` makes for it), `flags[cell]` says which, and each workgroup's count of cells inside
//                   goes to `counts[workgroup]`;
//   compact_scan    one workgroup: `counts` becomes the exclusive prefix sum of the workgroup counts, the total
//                   goes to `counts[groups]` and the workgroups of the measures pass to `args` (an indirect
//                   dispatch: the host never waits for the count);
//   compact_scatter one invocation per cell: a cell inside 𝒜 writes its chunk index to `list[offset]`, where
//                   offset is its workgroup's prefix plus the cells inside before it in the workgroup, so the
//                   list is in ascending cell order whatever the scheduling (deterministic);
//   compact_measure one invocation per listed cell: `evaluate` (the same function `main` calls) for cell
//                   list[i], which writes its fields where `main` would have. The fields are therefore the same
//                   bytes as without compaction, and the reductions and readback that follow are unchanged.
//
// Workgroup w of the per-cell passes holds cells w·WG … w·WG + WG − 1 (w = wid.x + wid.y · nwg.x, the layout of
// crate::gpu::Gpu::dispatch); `counts` holds one word per workgroup and the total.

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
    evaluate(select(cell, i, P.compact_out != 0u), closure(cell));
}
