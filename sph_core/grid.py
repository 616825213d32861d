"""Uniform grid with spatial hashing: cell coordinates and cell keys, written once.

Cell size = h (the support radius), so all neighbours of a particle lie in the
3 x 3 x 3 block of cells around its own (Green 2010, "Particle Simulation using
CUDA"; Lague 2023, "Coding Adventure: Simulating Fluids").

Two key functions (``Scene.hash``):

``"prime"`` (default, thesis-faithful)
    The XOR of the cell coordinates times three large primes (Teschner et al.
    2003, "Optimized Spatial Hashing for Collision Detection of Deformable
    Objects"), masked to the table size.  Neighbouring cells get unrelated keys,
    so a key-sorted particle array scatters a neighbourhood over memory.

``"linear"`` (locality-preserving)
    The row-major index of the cell inside the container's cell grid, masked to
    the table size.  Cells adjacent in x get consecutive keys, so after a
    counting sort the three x-adjacent cells of a row are one contiguous range.

The table size is a power of two (``Scene.table_size``; by default the smallest
>= 2 N), so ``key & (table_size - 1)`` is a non-negative modulo for negative
hashes too.  Distinct cells that share a key are rejected by the distance test:
they cost time, never correctness.

Like :mod:`sph_core.physics`, the functions are plain integer arithmetic so the
same source is compiled by Numba and by Taichi.  Cell coordinates use floor
division (``x // h``), which rounds towards minus infinity, so negative
positions hash correctly.
"""
from __future__ import annotations

PRIME_X = 73856093
PRIME_Y = 19349663
PRIME_Z = 83492791

HASHES = ("prime", "linear")


def cell_coordinate(x, h):
    """floor(x / h) as an integer (floor, not truncation: negative x is fine)."""
    return int(x // h)


def prime_key(cx, cy, cz, mask):
    """Teschner et al. (2003) hash of a cell, masked to the table: (cx p1 ^ cy p2 ^ cz p3) & mask."""
    return ((cx * PRIME_X) ^ (cy * PRIME_Y) ^ (cz * PRIME_Z)) & mask


def linear_key(cx, cy, cz, ox, oy, oz, nx, ny, mask):
    """Row-major cell index relative to the grid origin cell (ox, oy, oz), masked to the table."""
    return ((cx - ox) + nx * ((cy - oy) + ny * (cz - oz))) & mask


def default_table_size(n: int) -> int:
    """The smallest power of two >= 2 n (at least 2)."""
    size = 2
    while size < 2 * n:
        size *= 2
    return size


def grid_layout(box_min, box_max, h):
    """Origin cell and cell counts of the container's grid, for :func:`linear_key`.

    Returns ``(ox, oy, oz, nx, ny, nz)`` with ``o = floor(box_min / h)`` and
    ``n = floor(box_max / h) - o + 1`` per axis.
    """
    o = [cell_coordinate(lo, h) for lo in box_min]
    n = [cell_coordinate(hi, h) - o_ + 1 for hi, o_ in zip(box_max, o)]
    return (*o, *n)
