"""The Taichi drivers' sort kernels, which read no model.

taichi-hostsort's cell start/end table over the order the host sorted, and the taichi
driver's counting sort on the device: atomic count per key, an exclusive prefix sum by a
two-level block scan of our own (``SCAN_BLOCK`` entries per block), scatter, then each
bucket put in index order so that the result is deterministic.  The cell keys
(``k_keys``) and the drivers that run these kernels are in
:mod:`sph_core.sim.drivers.taichi_gpu`.
"""
# no "from __future__ import annotations": Taichi reads kernel annotations as objects

import os

# keep stdout clean for --json: no import banner
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
import taichi as ti


@ti.kernel
def k_clear_cell_start(cell_start: ti.types.ndarray()):
    for k in cell_start:
        cell_start[k] = -1


@ti.kernel
def k_build_cell_start(
    order: ti.types.ndarray(), keys: ti.types.ndarray(), cell_start: ti.types.ndarray(), cell_end: ti.types.ndarray()
):
    n = order.shape[0]
    for s in order:
        k = keys[order[s]]
        if s == 0 or keys[order[s - 1]] != k:
            cell_start[k] = s
        if s == n - 1 or keys[order[s + 1]] != k:
            cell_end[k] = s + 1


@ti.kernel
def k_fill(a: ti.types.ndarray(), value: ti.i32):
    for k in a:
        a[k] = value


@ti.kernel
def k_count(keys: ti.types.ndarray(), counts: ti.types.ndarray()):
    for i in keys:
        ti.atomic_add(counts[keys[i] + 1], 1)


SCAN_BLOCK = 512


@ti.kernel
def k_scan_blocks(a: ti.types.ndarray(), block_sums: ti.types.ndarray()):
    """Inclusive scan inside each block of SCAN_BLOCK entries (one thread per block)."""
    m = a.shape[0]
    for b in block_sums:
        acc = 0
        for q in range(b * SCAN_BLOCK, ti.min((b + 1) * SCAN_BLOCK, m)):
            acc += a[q]
            a[q] = acc
        block_sums[b] = acc


@ti.kernel
def k_scan_block_sums(block_sums: ti.types.ndarray()):
    """Exclusive scan of the block totals (few entries: serial)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        acc = 0
        for b in range(block_sums.shape[0]):
            t = block_sums[b]
            block_sums[b] = acc
            acc += t


@ti.kernel
def k_add_block_offsets(a: ti.types.ndarray(), block_sums: ti.types.ndarray()):
    for q in a:
        a[q] += block_sums[q // SCAN_BLOCK]


@ti.kernel
def k_scatter(keys: ti.types.ndarray(), start: ti.types.ndarray(), fill: ti.types.ndarray(), perm: ti.types.ndarray()):
    for i in keys:
        k = keys[i]
        slot = start[k] + ti.atomic_add(fill[k], 1)
        perm[slot] = i


@ti.kernel
def k_order_buckets(start: ti.types.ndarray(), perm: ti.types.ndarray()):
    """Insertion-sort every bucket by particle index: atomics leave them in any order."""
    for k in range(start.shape[0] - 1):
        for a in range(start[k] + 1, start[k + 1]):
            v = perm[a]
            b = a - 1
            while b >= start[k] and perm[b] > v:
                perm[b + 1] = perm[b]
                b -= 1
            perm[b + 1] = v
