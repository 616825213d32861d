"""numba-parallel's kernels: the grid by counting sort and the particle data reordered
by key, the neighbour search that records the neighbour list (particle by particle, or
cell by cell with LLVM vector intrinsics), the Verlet list, the passes over a list
(density, the extrapolated walls, forces, continuity) and the norms of the adaptive
step.  Plain functions, compiled per model by
:func:`sph_core.sim.drivers.numba_build.build`; the grid helpers, the integration and the
mirror ghost pass are :mod:`sph_core.sim.drivers.numba_walk`'s.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import prange
from numba.extending import intrinsic

from sph_core.sim.drivers.numba_build import _PARALLEL, _compiled, _opts, inline

# numba_walk's helpers and the names bound in each model's compiled namespace
# (sph_core.sim.model.namespace): the model's flags and formulas, the pair terms and the
# grid's functions.  Imported so that the linter checks every other name; the compiled
# copies read the namespace's own.
from sph_core.sim.drivers.numba_walk import _cell, _cells_and_keys, _fixed, _id, _key
from sph_core.sim.grid import LINEAR
from sph_core.sim.model.placeholders import (
    CONTINUITY,
    DIFFUSION,
    EXTRAPOLATED_WALLS,
    VISCOSITY_ALONG_R,
)
from sph_core.sim.physics import (
    pair_continuity_rate,
    pair_density,
    pair_diffusion,
    pair_rates,
    pair_wall_share,
    pressure,
    wall_state,
    wall_velocity,
)


@_compiled(**_PARALLEL)
def parallel_keys(x, P, hash_id, layout, mask, keys, cells):
    for i in prange(x.shape[0]):
        cells[i], keys[i] = _cells_and_keys(x, i, P, hash_id, layout, mask)


@_compiled(**_opts)
def counting_sort(keys, start, perm, fill, used):
    """Stable counting sort by key: sorted slots start[k] .. start[k+1] hold key k.

    ``start`` has table_size + 1 entries (exclusive prefix sum of the counts),
    so an empty key has an empty range and consecutive keys are adjacent ranges.
    ``used``: the keys are expected below it (a linear grid that fits in the table:
    its cell count), so only start[:used + 1] is counted and summed and the rest is
    set to n; a key at or above it (a particle outside the grid) sorts the whole
    table instead.  ``fill``: scratch of table_size entries.
    """
    n = keys.shape[0]
    top = 0
    for i in range(n):
        top = max(top, keys[i])
    if top >= used:
        used = start.shape[0] - 1
    start[: used + 1] = 0
    for i in range(n):  # keys and slots are >= 0: unsigned, no wrap-around test
        start[np.uint64(keys[i] + 1)] += 1
    for k in range(1, used + 1):
        start[k] += start[k - 1]
    start[used + 1 :] = n
    fill[:used] = start[:used]
    for i in range(n):
        k = np.uint64(keys[i])
        perm[np.uint64(fill[k])] = i
        fill[k] += 1


@_compiled(**_PARALLEL)
def parallel_gather(perm, x, v, rho, ids, cells, x_out, v_out, rho_out, ids_out, cells_out, xs_out):
    """Particle data into key order (the density too where it is carried: continuity);
    where ``xs_out`` has columns (3, n + spare), the positions also by axis into it, what
    the search cell by cell loads (:func:`parallel_density_cells`)."""
    axes = xs_out.shape[1] > 0
    for s in prange(perm.shape[0]):
        i = perm[s]
        for d in range(3):
            x_out[s, d] = x[i, d]
            if axes:
                xs_out[d, s] = x[i, d]
            v_out[s, d] = v[i, d]
        ids_out[s] = ids[i]
        cells_out[s] = cells[i]
        if CONTINUITY:
            rho_out[s] = rho[i]


@inline
def _scan(x, P, cells, i, j0, j1, id_lo, id_hi, nbr, count, rho_i):
    """Sorted particles j0..j1-1 whose cell id is in [id_lo, id_hi]: add to rho_i and the list.

    Branch-free in the common case: the candidate is written to the list slot
    unconditionally and the count advances only for a neighbour; the kernel is
    evaluated at min(r^2, h^2), where every kernel is exactly zero.
    """
    xi0 = x[i, 0]
    xi1 = x[i, 1]
    xi2 = x[i, 2]
    last = nbr.shape[1] - 1
    for j in range(j0, j1):
        c = cells[j]
        if c < id_lo or c > id_hi:
            continue
        rx = xi0 - x[j, 0]
        ry = xi1 - x[j, 1]
        rz = xi2 - x[j, 2]
        r2 = min(rx * rx + ry * ry + rz * rz, P.h2)
        rho_i += pair_density(P.mass, r2, P)
        nbr[i, min(count, last)] = j
        count += (r2 < P.h2) & (j != i)
    return count, rho_i


@inline
def _search_one(x, P, hash_id, layout, mask, start, cells, nbr, i):
    """Particle i's 27 cells, key by key with the cell-id test (any key, any grid): its
    list (pairs 0 < r < h) in ``nbr[i]`` and its summation density."""
    cx, cy, cz = _cell(x, i, P.h)
    count = 0
    rho_i = P.h2 - P.h2  # zero in the driver's precision
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            row = _id(cx - 1, cy + dy, cz + dz, layout)  # leftmost cell of the row
            k0 = row & mask
            if hash_id == LINEAR and k0 + 2 <= mask:
                # keys k0, k0+1, k0+2 are the row's three cells: one range
                count, rho_i = _scan(x, P, cells, i, start[k0], start[k0 + 3], row, row + 2, nbr, count, rho_i)
            else:
                for dx in range(-1, 2):
                    k = _key(cx + dx, cy + dy, cz + dz, hash_id, layout, mask)
                    target = row + dx + 1
                    count, rho_i = _scan(x, P, cells, i, start[k], start[k + 1], target, target, nbr, count, rho_i)
    return count, rho_i


@intrinsic
def _cttz(typingctx, bits):
    """The index of the lowest set bit of a non-zero unsigned integer (LLVM's cttz)."""

    def codegen(context, builder, sig, args):
        return builder.cttz(args[0], ir.Constant(ir.IntType(1), 1))

    return bits(bits), codegen


def _vector_pointer(context, builder, aryty, ary, index, lanes):
    """A pointer to ``lanes`` consecutive elements of a Numba array from ``index`` on, the
    vector type it points to, and the alignment a load or store through it may assume
    (one element's: the array's, not the vector's)."""
    data = context.make_array(aryty)(context, builder, ary).data
    vecty = ir.VectorType(context.get_data_type(aryty.dtype), lanes)
    ptr = builder.bitcast(builder.gep(data, [index]), vecty.as_pointer())
    return ptr, vecty, aryty.dtype.bitwidth // 8


def _splat(builder, value, vecty):
    """``value`` in every lane of a vector of type ``vecty``."""
    undef = ir.Constant(vecty, ir.Undefined)
    one = builder.insert_element(undef, value, ir.Constant(ir.IntType(32), 0))
    zeros = ir.Constant(ir.VectorType(ir.IntType(32), vecty.count), [0] * vecty.count)
    return builder.shuffle_vector(one, undef, zeros)


# The search's vector operations, in LLVM's target-independent vector IR: the compiler
# lowers them to the machine's own instructions (AVX compares and mask moves on x86).
# Written by hand because Numba's signed array indices carry a negative-index test
# that keeps LLVM from vectorising a copy from a computed offset, and LLVM does not
# recognise a loop of compares and shifts as a mask move.  No bounds checks: every
# caller keeps its ranges inside the arrays.


@intrinsic
def _below64(typingctx, arr, start, limit):
    """Bit l (l = 0..63) set where ``arr[start + l] < limit``: one compare of 64 lanes."""
    sig = numba.types.uint64(arr, start, limit)

    def codegen(context, builder, sig, args):
        aryty, _, limty = sig.args
        ptr, vecty, align = _vector_pointer(context, builder, aryty, args[0], args[1], 64)
        lim = _splat(builder, context.cast(builder, args[2], limty, aryty.dtype), vecty)
        below = builder.fcmp_ordered("<", builder.load(ptr, align=align), lim)
        return builder.bitcast(below, ir.IntType(64))

    return sig, codegen


@intrinsic
def _copy8(typingctx, src, s, dst, d):
    """``dst[d:d + 8] = src[s:s + 8]``: one vector load and one store (same dtypes only)."""
    if src.dtype != dst.dtype:
        raise numba.core.errors.TypingError(
            f"_copy8 copies between arrays of one dtype, got {src.dtype} and {dst.dtype}"
        )
    sig = numba.types.void(src, s, dst, d)

    def codegen(context, builder, sig, args):
        sty, _, dty, _ = sig.args
        src_ptr, _, align = _vector_pointer(context, builder, sty, args[0], args[1], 8)
        dst_ptr, _, _ = _vector_pointer(context, builder, dty, args[2], args[3], 8)
        builder.store(builder.load(src_ptr, align=align), dst_ptr, align=align)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _iota8(typingctx, j, dst, d):
    """``dst[d + l] = j + l`` for l = 0..7: one vector store."""
    sig = numba.types.void(j, dst, d)

    def codegen(context, builder, sig, args):
        jty, dty, _ = sig.args
        ptr, vecty, align = _vector_pointer(context, builder, dty, args[1], args[2], 8)
        first = _splat(builder, context.cast(builder, args[0], jty, dty.dtype), vecty)
        builder.store(builder.add(first, ir.Constant(vecty, list(range(8)))), ptr, align=align)
        return context.get_dummy_value()

    return sig, codegen


SEARCH_SHARED = 3  # the fewest particles in a cell for which copying its candidates pays
# the same for the Verlet list's build, in cells of the reach: a lone particle's fallback
# walks 27 of those key by key, dearer than the copy (measured on the thesis lattice at
# 75,000 and skin 0.4 h, 2 threads: 4.1 ms per build at 1, 4.7 at 2, 8.0 at 3), so the
# list is built cell by cell at any density
LIST_SHARED = 1
# the most cells per particle for which numba-parallel with a skin widens its key table to
# the Verlet list's grid (NumbaParallel._widen_table): the counting sort sums those cells
# at every rebuild
LIST_TABLE_PER_PARTICLE = 32
# the fewest particles per cell of h at the initial spacing, (h / spacing)^3, for which the
# driver searches cell by cell (the thesis lattice: 1.17; h = 2 spacings: 8)
CELL_SEARCH_PER_CELL = 3.0
SEARCH_CAP = 1024  # the most candidates (particles in the 27 cells) a cell's search buffers hold
# the spare columns of the positions by axis (the reorder's ``xs``): the search copies
# its candidates 8 at a time and may read up to 7 past a row's last particle
SEARCH_SPARE = 8


@inline
def _exact_rows(x, i, P, hash_id, layout, nz):
    """The first row id of the nine rows of three cells around particle i's cell, and
    whether they are exact: linear keys that are the cell ids themselves (the grid fits
    in the table: ``nz`` > 0, the grid's third cell count) and a cell inside the grid,
    so that each row is one key range holding only its own three cells."""
    cx, cy, cz = _cell(x, i, P.h)
    ux = cx - layout[0]
    uy = cy - layout[1]
    uz = cz - layout[2]
    exact = hash_id == LINEAR and nz > 0 and 1 <= ux <= layout[3] - 2 and 1 <= uy <= layout[4] - 2 and 1 <= uz <= nz - 2
    return exact, _id(cx - 1, cy - 1, cz - 1, layout)


@_compiled(**_PARALLEL)
def parallel_density(x, rho, p, P, hash_id, layout, mask, start, cells, nbr, nbr_count):
    """Density (summation) + pressure, recording the neighbour list (pairs 0 < r < h),
    particle by particle (:func:`_search_one`); x is sorted by key."""
    for i in prange(x.shape[0]):
        count, rho_i = _search_one(x, P, hash_id, layout, mask, start, cells, nbr, i)
        nbr_count[i] = count
        if not CONTINUITY:
            rho[i] = rho_i
        p[i] = pressure(rho[i], P)


@_compiled(**_PARALLEL)
def parallel_density_cells(x, xs, rho, p, P, hash_id, layout, start, cells, nbr, nbr_count, shared):
    """Density (summation) + pressure, recording the neighbour list (pairs 0 < r < h);
    x is sorted by key, ``xs`` holds the same positions by axis (3, n + ``SEARCH_SPARE``).
    ``layout``: the grid's (ox, oy, oz, nx, ny, nz), its third cell count last (0: no
    exact rows); the key table's mask is its size less one (``start`` holds size + 1
    bucket starts).
    With P = the Verlet list's reach (h + skin, cells of that size) it builds that list
    (its density and pressure at the reach are then scratch).

    Cell by cell, in ``chunks`` runs of the sorted data, one task each.  Where a cell's
    nine rows are exact key ranges (:func:`_exact_rows`) their particles, the candidates
    of every particle in the cell, are copied once into contiguous buffers, 8 at a time
    (:func:`_copy8`; a row's last block runs past its end and the next row overwrites
    the excess).  Each particle's distances to them are one loop that LLVM vectorises,
    the neighbours come out of a bit mask per 64 candidates (:func:`_below64`: one bit
    per r < h, walked set bit by set bit), and the density is summed on the way from
    those distances (the self term in its slot's place: the order of :func:`_search_one`).
    Other cells (other keys, the grid's edge, fewer than ``shared`` particles: the
    caller's ``SEARCH_SHARED`` or ``LIST_SHARED``, more than ``SEARCH_CAP`` candidates)
    walk their cells key by key with the cell-id test (:func:`_search_one`).  The walk
    indexes with unsigned integers, which Numba does not test for negative (wrap-around)
    values.
    """
    n = x.shape[0]
    nz = layout[5]
    mask = start.shape[0] - 2
    chunks = max(1, min(n, TASKS))
    last = np.uint64(nbr.shape[1] - 1)
    nx = layout[3]
    ny = layout[4]
    x0 = xs[0]
    x1 = xs[1]
    x2 = xs[2]
    for t in prange(chunks):
        bx = np.empty(SEARCH_CAP + 8, x.dtype)  # a row's last copy of 8 may run 7 past the cap
        by = np.empty_like(bx)
        bz = np.empty_like(bx)
        bj = np.empty(SEARCH_CAP + 8, np.int64)
        r2 = np.empty(SEARCH_CAP + 64, x.dtype)  # whole masks of 64
        i = t * n // chunks
        while 0 < i < n and cells[i - 1] == cells[i]:
            i += 1  # the cell began in the chunk before: its task's
        end = (t + 1) * n // chunks
        while i < end:
            c = cells[i]
            i1 = i + 1
            while i1 < n and cells[i1] == c:
                i1 += 1
            exact, row0 = _exact_rows(x, i, P, hash_id, layout, nz)
            exact = exact and i1 - i >= shared
            m = 0
            if exact:
                for dz in range(3):
                    for dy in range(3):
                        row = row0 + nx * (dy + ny * dz)
                        j0 = start[row]
                        k = start[row + 3] - j0
                        exact = exact and m + k <= SEARCH_CAP
                        if exact:
                            for u in range(0, k, 8):
                                _copy8(x0, j0 + u, bx, m + u)
                                _copy8(x1, j0 + u, by, m + u)
                                _copy8(x2, j0 + u, bz, m + u)
                                _iota8(j0 + u, bj, m + u)
                            m += k
            m64 = (m + 63) // 64 * 64
            r2[m:m64] = P.h2  # padding of the masks: never within reach
            for a in range(i, i1):
                if not exact:
                    count, rho_i = _search_one(x, P, hash_id, layout, mask, start, cells, nbr, a)
                else:
                    xa = x0[a]
                    ya = x1[a]
                    za = x2[a]
                    for u in range(m):
                        ex = xa - bx[u]
                        ey = ya - by[u]
                        ez = za - bz[u]
                        r2[u] = ex * ex + ey * ey + ez * ez
                    ua = np.uint64(a)
                    found = np.uint64(0)
                    rho_i = P.h2 - P.h2
                    for b in range(0, m64, 64):
                        bits = _below64(r2, b, P.h2)
                        while bits:
                            u = np.uint64(b) + _cttz(bits)
                            j = bj[u]
                            nbr[ua, min(found, last)] = j
                            found += np.uint64(j != a)
                            if not CONTINUITY:  # the self term too, in its slot's place
                                rho_i += pair_density(P.mass, r2[u], P)
                            bits &= bits - np.uint64(1)
                    count = np.int64(found)
                nbr_count[a] = count
                if not CONTINUITY:
                    rho[a] = rho_i
                p[a] = pressure(rho[a], P)
            i = i1


@_compiled(**_PARALLEL)
def parallel_list(x, R, cell, split, hash_id, layout, mask, start, cells, nbr, nbr_count):
    """The Verlet list: every pair within R.h (h + skin), x sorted by the keys of cells of
    size ``cell`` = R.h / ``split``, each cell's candidates walked by :func:`_scan` (its
    density left unused).  Of the (2 split + 1)^3 cells around a particle only
    the rows (y, z) whose nearest point lies within R.h are walked, each over its
    2 split + 1 x cells (one key range with the linear key): smaller cells, fewer
    candidates."""
    reach2 = R.h2
    zero = R.h2 - R.h2  # the density _scan sums on the way is not used: LLVM drops it
    for i in prange(x.shape[0]):
        yi = x[i, 1]
        zi = x[i, 2]
        cx, cy, cz = _cell(x, i, cell)
        # the x cells within reach are cx - split .. cx + split: floor((x -+ R) / cell)
        # is cx -+ split exactly (cell = R / split), and no narrower range is safe in float
        x_lo = cx - split
        x_hi = cx + split
        count = 0
        for dz in range(-split, split + 1):
            z0 = (cz + dz) * cell  # the row's nearest z to the particle
            ez = max(z0 - zi, zi - (z0 + cell), 0.0)
            for dy in range(-split, split + 1):
                y0 = (cy + dy) * cell
                ey = max(y0 - yi, yi - (y0 + cell), 0.0)
                if ey * ey + ez * ez >= reach2:
                    continue  # the whole row is out of reach
                first = _id(x_lo, cy + dy, cz + dz, layout)
                last = first + (x_hi - x_lo)
                k0 = first & mask
                if hash_id == LINEAR and k0 + (x_hi - x_lo) <= mask:
                    j0, j1 = start[k0], start[k0 + x_hi - x_lo + 1]
                    count, _ = _scan(x, R, cells, i, j0, j1, first, last, nbr, count, zero)
                else:
                    for cxx in range(x_lo, x_hi + 1):
                        k = _key(cxx, cy + dy, cz + dz, hash_id, layout, mask)
                        target = first + cxx - x_lo
                        count, _ = _scan(x, R, cells, i, start[k], start[k + 1], target, target, nbr, count, zero)
        nbr_count[i] = count


@_compiled(**_PARALLEL)
def parallel_list_density(x, rho, p, P, nbr, nbr_count, near, near_count, compact):
    """Density (summation: the self term, then the list) + pressure over a given neighbour
    list; with ``compact``, its pairs within h (0 < r < h) into ``near`` / ``near_count``,
    the list the force passes read (a Verlet list also holds the skin's pairs, where the
    kernel, evaluated at min(r^2, h^2), is exactly zero).  Branch-free like :func:`_scan`."""
    last = near.shape[1] - 1
    for i in prange(x.shape[0]):
        rho_i = pair_density(P.mass, P.h2 - P.h2, P)
        count = 0
        for q in range(nbr_count[i]):
            j = np.uint64(nbr[i, q])
            rx = x[i, 0] - x[j, 0]
            ry = x[i, 1] - x[j, 1]
            rz = x[i, 2] - x[j, 2]
            r2 = min(rx * rx + ry * ry + rz * rz, P.h2)
            rho_i += pair_density(P.mass, r2, P)
            if compact:
                near[i, min(count, last)] = j
                count += r2 < P.h2
        if compact:
            near_count[i] = count
        if not CONTINUITY:
            rho[i] = rho_i
        p[i] = pressure(rho[i], P)


@_compiled(**_PARALLEL)
def max_moved2(x, x_built):
    """The largest squared displacement of any particle since the list was built (f64)."""
    n = x.shape[0]
    d2 = np.zeros(n, np.float64)
    for i in prange(n):
        s = 0.0
        for d in range(3):
            e = np.float64(x[i, d]) - np.float64(x_built[i, d])
            s += e * e
        d2[i] = s
    return d2.max() if n else 0.0


@inline
def _pair(x, i, j):
    """The pair vector r_ij = x_i - x_j and its square length (of the list loops)."""
    rx = x[i, 0] - x[j, 0]
    ry = x[i, 1] - x[j, 1]
    rz = x[i, 2] - x[j, 2]
    return rx, ry, rz, rx * rx + ry * ry + rz * rz


@_compiled(**_PARALLEL)
def parallel_wall_state(x, rho, p, P, nbr, nbr_count, ids, nf):
    """Extrapolated walls (``EXTRAPOLATED_WALLS``): every wall particle's density and
    pressure from the fluid in its neighbour list (pairs within h; physics.wall_state)."""
    for i in prange(x.shape[0]):
        if _fixed(ids, i, nf):
            s_w = P.h2 - P.h2
            s_p = s_w
            for q in range(nbr_count[i]):
                j = np.uint64(nbr[i, q])
                if ids[j] < nf:
                    rx, ry, rz, r2 = _pair(x, i, j)
                    w, wp = pair_wall_share(rho[j], p[j], r2, P.gx * rx + P.gy * ry + P.gz * rz, P)
                    s_w += w
                    s_p += wp
            rho[i], p[i] = wall_state(s_w, s_p, P)


@_compiled(**_PARALLEL)
def parallel_wall_velocity(x, v, P, nbr, nbr_count, ids, nf):
    """No-slip extrapolated walls (``EXTRAPOLATED_WALLS`` and ``NO_SLIP``): every wall
    particle's ghost velocity from the fluid in its neighbour list (pairs within h;
    physics.wall_velocity), into its velocity slot for the force pass (the kick puts it
    back at rest).  A wall slot reads only fluid slots, which nothing writes here."""
    for i in prange(x.shape[0]):
        if _fixed(ids, i, nf):
            s_w = P.h2 - P.h2
            s_x = s_w
            s_y = s_w
            s_z = s_w
            for q in range(nbr_count[i]):
                j = np.uint64(nbr[i, q])
                if ids[j] < nf:
                    _, _, _, r2 = _pair(x, i, j)
                    w = kernel_w(r2, P)  # noqa: F821 - bound by the model
                    s_w += w
                    s_x += w * v[j, 0]
                    s_y += w * v[j, 1]
                    s_z += w * v[j, 2]
            v[i, 0], v[i, 1], v[i, 2] = wall_velocity(s_x, s_y, s_z, s_w)


@inline
def _wall_rates(x, rho, P, nbr, nbr_count, i):
    """A fixed wall particle's share of the force pass: only its density diffusion (its
    acceleration moves nothing); zero without ``DIFFUSION`` and for extrapolated walls,
    whose density follows from the fluid's (``EXTRAPOLATED_WALLS``)."""
    dr = P.h2 - P.h2
    if DIFFUSION and not EXTRAPOLATED_WALLS:
        for q in range(nbr_count[i]):
            j = np.uint64(nbr[i, q])
            rx, ry, rz, r2 = _pair(x, i, j)
            if r2 == 0:
                continue
            gr = P.gx * rx + P.gy * ry + P.gz * rz
            dr += pair_diffusion(P, P.mass, rho[i], rho[j], np.sqrt(r2), r2, gr)
    return dr


@inline
def _pair_accel(P, rho_i, p_i, rho_j, p_j, rx, ry, rz, r2, wx, wy, wz):
    """b's share of a's acceleration and d rho_a / dt, ``(ax, ay, az, drho)``, from the
    pair vector r_ab, its square length r2 (0 < r2 < h^2) and w = v_b - v_a
    (physics.pair_rates)."""
    vr = -(wx * rx + wy * ry + wz * rz)
    gr = P.gx * rx + P.gy * ry + P.gz * rz
    fp, fr, fv, drj = pair_rates(P, P.mass, rho_i, p_i, rho_j, p_j, np.sqrt(r2), r2, vr, gr)
    if VISCOSITY_ALONG_R:
        fp = fp + fr
    return fp * rx + fv * wx, fp * ry + fv * wy, fp * rz + fv * wz, drj


# the tasks of a pass in chunks (parallel_density_cells, parallel_forces): contiguous
# runs of sorted particles, more than the cores so that uneven runs balance
TASKS = 256
FORCES_BLOCK = 8  # the lanes of the buffered force loop (f32 in 256-bit registers)
FORCES_BUFFERED = 12  # the fewest neighbours for which a particle's force loop is buffered


@_compiled(**_PARALLEL)
def parallel_forces(x, v, rho, p, acc, drho, P, nbr, nbr_count, ids, nf, chunks):
    """Gravity + pressure + viscosity accelerations (and the density diffusion for
    continuity density) over the neighbour list (every pair within h), in ``chunks``
    runs of particles, one task each.  A fixed wall particle (``PARTICLE_WALLS``, id >=
    nf) gets its density diffusion alone and a zero acceleration: its pressure and
    viscous sums would move nothing.

    A particle with at least ``FORCES_BUFFERED`` neighbours copies their positions,
    velocities, densities and pressures into contiguous buffers, padded to a multiple
    of ``FORCES_BLOCK`` with points out of reach: its pair terms are then one loop that
    LLVM vectorises (a coincident or padding pair is evaluated at r = h and its terms
    selected away), and the sums run over the buffered terms in list order.  Fewer
    neighbours: the pair loop straight over the list, which the copy does not pay for.
    """
    n = x.shape[0]
    cap = nbr.shape[1] + FORCES_BLOCK
    for t in prange(chunks):
        # per neighbour: x, y, z, vx, vy, vz, rho, p; then the terms ax, ay, az, drho
        b = np.empty((12, cap), x.dtype)
        for i in range(t * n // chunks, (t + 1) * n // chunks):
            if _fixed(ids, i, nf):
                acc[i, 0] = acc[i, 1] = acc[i, 2] = 0.0
                drho[i] = _wall_rates(x, rho, P, nbr, nbr_count, i)
                continue
            m = nbr_count[i]
            ax = P.gx
            ay = P.gy
            az = P.gz
            dr = P.h2 - P.h2
            if m < FORCES_BUFFERED:
                for q in range(m):
                    j = np.uint64(nbr[i, q])
                    rx, ry, rz, r2 = _pair(x, i, j)
                    if r2 == 0:
                        continue  # a coincident pair exerts no force
                    wx = v[j, 0] - v[i, 0]
                    wy = v[j, 1] - v[i, 1]
                    wz = v[j, 2] - v[i, 2]
                    fx, fy, fz, drj = _pair_accel(P, rho[i], p[i], rho[j], p[j], rx, ry, rz, r2, wx, wy, wz)
                    ax += fx
                    ay += fy
                    az += fz
                    if DIFFUSION:
                        dr += drj
            else:
                for q in range(m):
                    j = np.uint64(nbr[i, q])  # >= 0: unsigned, no wrap-around test
                    b[0, q] = x[j, 0]
                    b[1, q] = x[j, 1]
                    b[2, q] = x[j, 2]
                    b[3, q] = v[j, 0]
                    b[4, q] = v[j, 1]
                    b[5, q] = v[j, 2]
                    b[6, q] = rho[j]
                    b[7, q] = p[j]
                m_pad = (m + FORCES_BLOCK - 1) // FORCES_BLOCK * FORCES_BLOCK
                for q in range(m, m_pad):  # padding: 2 h away, at rest, like i
                    b[0, q] = x[i, 0] + 2.0 * P.h
                    b[1, q] = x[i, 1]
                    b[2, q] = x[i, 2]
                    b[3, q] = b[4, q] = b[5, q] = 0.0
                    b[6, q] = rho[i]
                    b[7, q] = p[i]
                xi0 = x[i, 0]
                xi1 = x[i, 1]
                xi2 = x[i, 2]
                vi0 = v[i, 0]
                vi1 = v[i, 1]
                vi2 = v[i, 2]
                rho_i = rho[i]
                p_i = p[i]
                zero = P.h2 - P.h2
                for q in range(m_pad):
                    rx = xi0 - b[0, q]
                    ry = xi1 - b[1, q]
                    rz = xi2 - b[2, q]
                    r2 = rx * rx + ry * ry + rz * rz
                    near = (r2 > zero) & (r2 < P.h2)
                    fx, fy, fz, drj = _pair_accel(
                        P,
                        rho_i,
                        p_i,
                        b[6, q],
                        b[7, q],
                        rx,
                        ry,
                        rz,
                        r2 if near else P.h2,
                        b[3, q] - vi0,
                        b[4, q] - vi1,
                        b[5, q] - vi2,
                    )
                    b[8, q] = fx if near else zero
                    b[9, q] = fy if near else zero
                    b[10, q] = fz if near else zero
                    if DIFFUSION:
                        b[11, q] = drj if near else zero
                for q in range(m):
                    ax += b[8, q]
                    ay += b[9, q]
                    az += b[10, q]
                    if DIFFUSION:
                        dr += b[11, q]
            acc[i, 0] = ax
            acc[i, 1] = ay
            acc[i, 2] = az
            if CONTINUITY:
                drho[i] = dr


@_compiled(**_PARALLEL)
def parallel_continuity(x, v, drho, P, nbr, nbr_count, ids, nf):
    """Continuity density: adds sum_b m_b v_ab . grad W (after the kick) to drho.  A
    fixed wall particle sums over its fluid neighbours only: the kick has put every fixed
    particle at rest, so a pair of two has v_ab = 0 and adds exactly nothing (skipping it
    changes no bit of the sum, and most wall particles have no fluid in reach); under
    ``EXTRAPOLATED_WALLS`` it adds nothing, its density following from the fluid's
    before it is read (``parallel_wall_state``)."""
    for i in prange(x.shape[0]):
        dr = P.h2 - P.h2
        wall = _fixed(ids, i, nf)
        if wall and EXTRAPOLATED_WALLS:
            continue
        for q in range(nbr_count[i]):
            j = np.uint64(nbr[i, q])
            if wall and _fixed(ids, j, nf):
                continue
            rx, ry, rz, r2 = _pair(x, i, j)
            if r2 == 0:
                continue
            vr = (v[i, 0] - v[j, 0]) * rx + (v[i, 1] - v[j, 1]) * ry + (v[i, 2] - v[j, 2]) * rz
            dr += pair_continuity_rate(P.mass, np.sqrt(r2), r2, vr, P)
        drho[i] += dr


@_compiled(**_PARALLEL)
def max_norms(v, acc, ids, nf):
    """(max |v|, max |a|) over the moving particles, for the adaptive time step."""
    n = v.shape[0]
    vm = np.zeros(n, np.float64)
    am = np.zeros(n, np.float64)
    for i in prange(n):
        if not _fixed(ids, i, nf):  # a fixed wall's entries stay 0
            vm[i] = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
            am[i] = acc[i, 0] * acc[i, 0] + acc[i, 1] * acc[i, 1] + acc[i, 2] * acc[i, 2]
    return np.sqrt(vm.max()), np.sqrt(am.max())
