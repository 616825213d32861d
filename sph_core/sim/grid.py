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
hashes too.  Distinct cells that share a key cost time, never correctness:
every particle carries the unique index of its cell in the container's grid
(:func:`cell_id`), and a candidate found through a key is accepted only if it
lies in the cell being visited, so colliding cells are neither mixed up nor
counted twice when both are among the 27 neighbours; the distance test then
keeps the pairs with r < h.

Like :mod:`sph_core.sim.physics`, the functions are plain integer arithmetic so the
same source is compiled by Numba and by Taichi.  Cell coordinates use
``floor(x / h)``, which rounds towards minus infinity, so negative positions
hash correctly.
"""

from __future__ import annotations

from math import floor  # the Taichi driver compiles these functions with ti.floor instead

PRIME_X = 73856093
PRIME_Y = 19349663
PRIME_Z = 83492791

HASHES = ("prime", "linear")
PRIME, LINEAR = 0, 1  # the drivers' compile-time id of each key function (hash_id)


def key_id(name: str) -> int:
    """The drivers' id of key function ``name`` (``Scene.hash``): PRIME or LINEAR."""
    return HASHES.index(name)


def cell_coordinate(x, h):
    """floor(x / h) as an integer (floor, not truncation: negative x is fine)."""
    return int(floor(x / h))


def prime_key(cx, cy, cz, mask):
    """Teschner et al. (2003) hash of a cell, masked to the table: (cx p1 ^ cy p2 ^ cz p3) & mask."""
    return ((cx * PRIME_X) ^ (cy * PRIME_Y) ^ (cz * PRIME_Z)) & mask


def cell_id(cx, cy, cz, ox, oy, oz, nx, ny):
    """Row-major index of a cell in the container's (padded) grid with origin cell (ox, oy, oz).

    Unique for every cell of the grid: drivers store it per particle so that a
    particle found through a shared key is accepted only if it really lies in
    the cell being visited (no double counting when two of the 27 cells collide).
    """
    return (cx - ox) + nx * ((cy - oy) + ny * (cz - oz))


def linear_key(cx, cy, cz, ox, oy, oz, nx, ny, mask):
    """Locality-preserving key: the cell's row-major index, masked to the table."""
    return cell_id(cx, cy, cz, ox, oy, oz, nx, ny) & mask


def default_table_size(n: int) -> int:
    """The smallest power of two >= 2 n (at least 2)."""
    size = 2
    while size < 2 * n:
        size *= 2
    return size


def grid_layout(box_min, box_max, h):
    """Origin cell and cell counts of the container's grid, padded by two cells per side.

    Returns ``(ox, oy, oz, nx, ny, nz)`` with ``o = floor(box_min / h) - 2`` and
    ``n = floor(box_max / h) + 2 - o + 1`` per axis, so every cell of the
    3 x 3 x 3 neighbourhood of an in-box particle, and of its mirror images up to
    h beyond a wall (``boundary="mirror"``), has a distinct :func:`cell_id` in
    ``[0, nx ny nz)``.
    """
    o = [cell_coordinate(lo, h) - 2 for lo in box_min]
    n = [cell_coordinate(hi, h) + 2 - o_ + 1 for hi, o_ in zip(box_max, o)]
    return (*o, *n)


def grid_params(box_min, box_max, h, table_size):
    """``(ox, oy, oz, nx, ny, mask)``: what the drivers' kernels need to key and identify
    cells: the origin cell and the first two cell counts of :func:`grid_layout` (a
    :func:`cell_id` needs no third) and the table's mask, ``table_size - 1``."""
    ox, oy, oz, nx, ny, _nz = grid_layout(box_min, box_max, h)
    return ox, oy, oz, nx, ny, table_size - 1
