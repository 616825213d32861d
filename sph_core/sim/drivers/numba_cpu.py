"""Numba CPU drivers.

``numba-serial``
    The thesis's CPU version, made faithful: single-threaded loops in the
    thesis's kernel order (keys, sort, cell-start table, density, pressure,
    pressure force, viscosity, integrate, collisions), particle indices sorted
    by cell key with a comparison sort (``np.argsort``, the thesis's
    ``Array.Sort``), particle data left in its original order, every
    neighbour pass walking the 27 cells again.

``numba-parallel``
    The optimised CPU version the thesis did not have: ``prange`` over particles
    on all cores; the grid built by a counting sort (count per key, prefix sum,
    stable scatter) instead of a comparison sort; particle data reordered by
    key every step so neighbours are close in memory; the neighbour list found
    in the density pass is reused by the force pass.  With the locality-
    preserving ``linear`` key, the three x-adjacent cells of a row have
    consecutive keys and are read as one contiguous range: 9 ranges per
    particle instead of 27 cells.

Both compile the formulas of :mod:`sph_core.sim.physics` and :mod:`sph_core.sim.grid`
with ``numba.njit``; nothing here retypes a formula.  A candidate found
through a key is accepted only if its stored cell id is the visited cell's
(see :mod:`sph_core.sim.grid`), so hash collisions never produce wrong neighbours.

This module holds the two drivers.  Their kernels are plain functions in
:mod:`sph_core.sim.drivers.numba_walk` (the grid helpers, the integration and the
neighbour walk both drivers share, and numba-serial's passes) and
:mod:`sph_core.sim.drivers.numba_lists` (numba-parallel's: counting sort, search,
neighbour and Verlet lists, the passes over a list), compiled per model by
:func:`sph_core.sim.drivers.numba_build.build`.
"""

from __future__ import annotations

import numba
import numpy as np

from sph_core.sim import grid as _grid
from sph_core.sim import model as _model
from sph_core.sim import physics as _phys
from sph_core.sim import walls as _walls
from sph_core.sim.drivers.base import Driver, State, in_particle_order
from sph_core.sim.drivers.numba_build import build
from sph_core.sim.drivers.numba_lists import (
    CELL_SEARCH_PER_CELL,
    LIST_SHARED,
    LIST_TABLE_PER_PARTICLE,
    SEARCH_SHARED,
    SEARCH_SPARE,
    TASKS,
)
from sph_core.sim.drivers.numba_walk import CONTINUITY_RATE, DENSITY, PRESSURE, VISCOSITY, Table


class _NumbaDriver(Driver):
    def __init__(self, scene):
        super().__init__(scene)
        self.dtype = np.dtype(scene.dtype)
        self.model = _model.resolve(scene)
        self.kern = build(self.model)
        self.mirror = self.model.flag("MIRROR")
        self.extrapolated = self.model.flag("EXTRAPOLATED_WALLS")
        # no-slip extrapolated walls: their ghost velocities before each force pass
        self.no_slip_walls = self.extrapolated and self.model.flag("NO_SLIP")
        self.P = _phys.step_params(scene)
        self.hash_id = _grid.key_id(scene.hash)
        *layout, mask = _grid.grid_params(*_walls.grid_box(scene), scene.h, scene.table_size)
        self.layout = np.array(layout, dtype=np.int64)
        self.table_size = scene.table_size
        self.mask = np.int64(mask)
        n = self.n_total
        self.acc = np.zeros((n, 3), self.dtype)
        self.drho = np.zeros(n, self.dtype)
        self.p = np.zeros(n, self.dtype)
        self.keys = np.zeros(n, np.int64)
        self.cells = np.zeros(n, np.int64)
        x, v = scene.initial_state()
        self.set_state(x, v)

    def _set_all(self, x, v, rho):
        self.x = np.array(x, dtype=self.dtype, order="C")
        self.v = np.array(v, dtype=self.dtype, order="C")
        # the carried density (continuity); zeros for the density pass to fill (summation)
        self.rho = np.zeros(self.n_total, self.dtype) if rho is None else np.array(rho, dtype=self.dtype)
        # ids[s]: the particle in slot s (walls: ids >= n_fluid)
        self.ids = np.arange(self.n_total, dtype=np.int64)

    def info(self) -> dict:
        d = super().info()
        d.update(
            backend="numba",
            arch="cpu",
            numba_version=numba.__version__,
            threads=self.threads(),
            table_size=self.table_size,
        )
        try:
            d["threading_layer"] = numba.threading_layer()
        except ValueError:  # no parallel function has run in this process
            d["threading_layer"] = None
        return d

    def threads(self) -> int:
        return 1

    def _forces_params(self):
        """Step parameters with the gravity of the current time (ramp)."""
        if self.scene.gravity_ramp_s <= 0:
            return self.P
        t = self.dtype.type
        gx, gy, gz = self.gravity_now()
        return self.P._replace(gx=t(gx), gy=t(gy), gz=t(gz))

    def _evaluate(self) -> None:
        """Density and pressure at the current positions, for a state read between steps.
        A carried density (continuity) with walls that do not follow from the fluid needs
        only its pressure, the EOS (:meth:`_eos`): the grid and the density pass would be redone
        on the same positions by the next step, whose results they do not change.  Else
        the grid and the density pass."""
        if self.continuity and not self.extrapolated:
            self._eos()
        else:
            self._grid()
            self._density()

    def _eos(self) -> None:
        self.kern.serial_eos(self.rho, self.p, self.P)

    def _integrate_params(self):
        """Step parameters with this step's dt (adaptive mode); advances the clock."""
        P, dt = self.P, self.scene.dt
        if self.scene.dt_mode == "adaptive":
            v_max, a_max = self.kern.max_norms(self.v, self.acc, self.ids, self.n_fluid)
            dt = self.dt_now(float(v_max), float(a_max))
            P = P._replace(dt=self.dtype.type(dt))
        # the clock in float64, as the Taichi drivers keep it: a float32 dt would take
        # 401 steps of 0.005 s to reach t = 2 s where they take 400
        self._advance_clock(float(dt))
        return P


class NumbaSerial(_NumbaDriver):
    """Thesis-faithful CPU baseline: one thread, comparison sort, three neighbour walks."""

    name = "numba-serial"
    description = "single-threaded Numba, thesis kernel order, argsort of cell keys"

    def __init__(self, scene):
        super().__init__(scene)
        self.cell_start = np.full(self.table_size, -1, np.int64)
        self.cell_end = np.zeros(self.table_size, np.int64)
        self.counts = np.zeros(self.n_total, np.int64)
        self.order = np.arange(self.n_total)

    def _grid(self):
        self.order = self.kern.serial_grid(
            self.x, self.P, self.hash_id, self.layout, self.mask, self.keys, self.cells, self.cell_start, self.cell_end
        )

    def _table(self):
        """The grid as the walks read it: argsorted slots, buckets cell_start .. cell_end."""
        return Table(
            self.hash_id,
            self.layout,
            self.mask,
            self.cells,
            self.order,
            self.cell_start,
            self.cell_end,
            0,
            True,
            self.P.h,
            self.ids,
            self.n_fluid,
        )

    def _arrays(self):
        return self.x, self.v, self.rho, self.p, self.acc, self.drho

    def _density(self):
        self.kern.serial_density(*self._arrays(), self.P, self._table(), self.counts)
        if self.extrapolated:
            self.kern.serial_wall_state(*self._arrays()[:4], self._forces_params(), self._table())

    def _forces(self):
        P = self._forces_params()
        if self.no_slip_walls:
            self.kern.serial_wall_velocity(*self._arrays()[:4], P, self._table())
        self.kern.serial_forces(*self._arrays(), P, self._table())

    def _integrate(self):
        P = self._integrate_params()
        k = self.kern
        if not self.continuity:
            k.serial_integrate(self.x, self.v, self.acc, self.ids, self.n_fluid, P)
            return
        k.serial_kick(self.v, self.acc, self.ids, self.n_fluid, P)
        k.serial_continuity(*self._arrays(), P, self._table())
        k.serial_drift(self.x, self.v, self.rho, self.drho, self.ids, self.n_fluid, P)

    def _state_all(self) -> State:
        self._evaluate()
        return State(self.x.copy(), self.v.copy(), self.rho.copy(), self.p.copy())

    def neighbours_mean(self) -> float:
        return float(self.counts[: self.n_fluid].mean())

    def neighbour_counts(self) -> np.ndarray:
        """Neighbours (0 < r < h) per particle (walls included) from the last density
        pass, particle order."""
        return self.counts.copy()


def _reach(scene) -> float:
    """The Verlet list's reach: h + skin, widened by a relative 1e-5 so that a pair's
    round-off at the edge of the reach cannot drop a neighbour."""
    return (scene.h + scene.skin) * (1.0 + 1e-5)


class NumbaParallel(_NumbaDriver):
    """Optimised CPU: prange, counting sort, key-ordered data, neighbour list.

    With ``scene.skin`` > 0 the neighbour list is a Verlet list: every pair within
    h + skin; the sort, the reorder and the list are redone (in the ``grid`` stage) only
    when some particle has moved more than skin / 2 since the last build, and between
    builds the density and force passes read the same list (the kernels are zero beyond
    h: the same pairs as a new list every step).  ``info()["list_rebuilds"]``: the lists
    built since the last :meth:`set_state`.  Without a skin the density pass searches
    cell by cell where cells are crowded (:func:`parallel_density_cells`), particle by
    particle otherwise; with one, the list is built the same way at the reach, in cells
    of the reach, wherever linear keys are those cells' ids (the key table widened to
    their grid, :meth:`_widen_table`) and the walls are not mirrors, else particle by
    particle (:func:`parallel_list`).  ``info()["search"]`` says which ("cells",
    "particles", "verlet, built cell by cell", "verlet, built particle by particle")."""

    name = "numba-parallel"
    description = "multi-threaded Numba (prange), counting sort, reordered data, neighbour list"

    def __init__(self, scene):
        super().__init__(scene)
        n = self.n_total
        if scene.skin > 0:
            self._widen_table(scene)
        self.start = np.zeros(self.table_size + 1, np.int64)
        self.fill = np.zeros(self.table_size, np.int64)  # the counting sort's scratch
        self.perm = np.zeros(n, np.int64)
        self.nbr = np.zeros((n, 32), np.int32)  # grows if a particle has more neighbours
        self.nbr_count = np.zeros(n, np.int64)
        # Without a skin, the search cell by cell (parallel_density_cells) where linear keys
        # are the cell ids themselves (the grid fits in the table; exact_nz: the grid's
        # third cell count) and a cell holds enough particles, at the initial spacing, to
        # share the copy of its candidates; particle by particle otherwise
        nz, fits, self.keys_used = self._grid_fit(scene.h)
        self.exact_nz = nz if fits else 0
        crowded = (scene.h / scene.spacing) ** 3 >= CELL_SEARCH_PER_CELL
        self.by_cell = fits and crowded and scene.skin <= 0
        # the search's grid with its third cell count (0: no exact rows)
        self.cells_layout = np.append(self.layout, self.exact_nz)
        self.chunks = max(1, min(n, TASKS))  # its tasks: contiguous runs of sorted particles
        self._spare = (
            np.empty_like(self.x),
            np.empty_like(self.v),
            np.empty_like(self.rho),
            np.empty_like(self.ids),
            np.empty_like(self.cells),
        )
        self.skin = float(scene.skin)
        if self.skin > 0:
            t = self.dtype.type
            reach = _reach(scene)
            self.R = self.P._replace(h=t(reach), h2=t(reach * reach))
            # the list built cell by cell (the search of parallel_density_cells at the reach,
            # in cells of the reach) where linear keys are the ids of those cells (the grid
            # fits in the table, _widen_table) and the walls are not mirrors; at any density
            # (LIST_SHARED); else particle by particle (parallel_list) in cells of half the
            # reach (fewer candidates per particle), or of the reach itself under mirror
            # walls, whose ghost walks visit the 27 cells around an image
            nz, fits, _used = self._grid_fit(reach)
            self.list_by_cell = fits and not self.mirror
            self.list_nz = nz if self.list_by_cell else 0
            self.split = 1 if self.mirror or self.list_by_cell else 2
            if self.list_by_cell:  # what the search cell by cell writes beside the list
                self._list_rho = np.zeros(n, self.dtype)
                self._list_p = np.zeros(n, self.dtype)
            self.list_cell = t(reach / self.split)
            self.C = self.P._replace(h=self.list_cell, h2=self.list_cell * self.list_cell)
            *layout, _mask = _grid.grid_params(*_walls.grid_box(scene), reach / self.split, scene.table_size)
            self.list_layout = np.array(layout, dtype=np.int64)
            self.list_cells_layout = np.append(self.list_layout, self.list_nz)
            *_fit, self.list_keys_used = self._grid_fit(reach / self.split)
            self.x_built = np.zeros_like(self.x)
            # the Verlet list's pairs within h at the current positions (the density pass's)
            self.near = np.zeros_like(self.nbr)
            self.near_count = np.zeros(n, np.int64)
        # the sorted positions by axis, which the reorder writes for the searches cell by cell
        self.xs = np.zeros((3, n + SEARCH_SPARE if self._by_axis() else 0), self.dtype)

    def _by_axis(self) -> bool:
        """Whether a search cell by cell reads the positions by axis (``xs``)."""
        return self.by_cell or (self.skin > 0 and self.list_by_cell)

    def _widen_table(self, scene) -> None:
        """With a skin and linear keys, a key table of the Verlet list's grid (cells of the
        reach) where the scene's is smaller and the grid has at most ``LIST_TABLE_PER_PARTICLE``
        cells per particle: then its keys are the cell ids and the list is built cell by
        cell.  With a skin the driver sorts by the list's cells only, so the table is the
        list's alone (``info()["table_size"]`` says which ran)."""
        if self.hash_id != _grid.LINEAR or self.mirror:
            return
        *_o, nx, ny, nz = _grid.grid_layout(*_walls.grid_box(scene), _reach(scene))
        cells = nx * ny * nz
        if self.table_size < cells <= LIST_TABLE_PER_PARTICLE * self.n_total:
            self.table_size = 1 << (cells - 1).bit_length()  # a power of 2: keys are id & mask
            self.mask = np.int64(self.table_size - 1)

    def _grid_fit(self, cell: float) -> tuple[int, bool, int]:
        """The grid of cells of size ``cell``: its third cell count, whether its linear keys
        are the cell ids themselves (linear key, the grid fits in the table), and how many
        keys the counting sort sums (the grid's cells if so, else the whole table)."""
        *_o, nx, ny, nz = _grid.grid_layout(*_walls.grid_box(self.scene), cell)
        fits = self.hash_id == _grid.LINEAR and nx * ny * nz <= self.table_size
        return nz, fits, nx * ny * nz if fits else self.table_size

    def threads(self) -> int:
        return numba.get_num_threads()

    def info(self) -> dict:
        d = super().info()
        search = "cells" if self.by_cell else "particles"
        if self.skin > 0:
            search = "verlet, built " + ("cell by cell" if self.list_by_cell else "particle by particle")
        d.update(skin=self.skin, list_rebuilds=self.list_rebuilds, search=search)
        return d

    def _set_all(self, x, v, rho):
        # data is kept in key order internally; ids[s] is the particle in sorted slot s
        super()._set_all(x, v, rho)
        self._built = False  # a new state needs a new list
        self.list_rebuilds = 0

    def _grid(self):
        if self.skin <= 0:
            self._sort(self.P, self.layout, self.keys_used)
            self.list_rebuilds += 1  # the density pass builds the list afresh
            return
        if self._built and self.kern.max_moved2(self.x, self.x_built) <= (0.5 * self.skin) ** 2:
            return  # no particle has moved more than skin / 2: the list still holds
        self._sort(self.C, self.list_layout, self.list_keys_used)
        self._build_list()

    def _sort(self, P, layout, used):
        """Keys (cells of size P.h), counting sort (keys expected below ``used``),
        particle data into key order."""
        k = self.kern
        k.parallel_keys(self.x, P, self.hash_id, layout, self.mask, self.keys, self.cells)
        k.counting_sort(self.keys, self.start, self.perm, self.fill, used)
        x2, v2, rho2, ids2, cells2 = self._spare
        k.parallel_gather(
            self.perm,
            self.x,
            self.v,
            self.rho,
            self.ids,
            self.cells,
            x2,
            v2,
            rho2,
            ids2,
            cells2,
            self.xs,
        )
        if self.continuity:  # else the summation density is recomputed: nothing to carry
            self.rho, rho2 = rho2, self.rho
        self._spare = (self.x, self.v, rho2, self.ids, self.cells)
        self.x, self.v, self.ids, self.cells = x2, v2, ids2, cells2

    def _build_list(self):
        """The Verlet list (pairs within h + skin) of the sorted data, and where they were."""
        k = self.kern
        grid = (self.hash_id, self.list_cells_layout if self.list_by_cell else self.list_layout)
        while True:
            table = (self.mask, self.start, self.cells, self.nbr, self.nbr_count)
            if self.list_by_cell:  # its density at the reach is scratch: the density pass sums h's
                k.parallel_density_cells(
                    self.x, self.xs, self._list_rho, self._list_p, self.R, *grid, *table[1:], LIST_SHARED
                )
            else:
                k.parallel_list(self.x, self.R, self.list_cell, self.split, *grid, *table)
            most = int(self.nbr_count.max())
            if most < self.nbr.shape[1]:  # the last slot is scratch for non-neighbours
                break
            self.nbr = np.zeros((self.n_total, max(most + 8, 2 * self.nbr.shape[1])), np.int32)
        np.copyto(self.x_built, self.x)
        self._built = True
        self.list_rebuilds += 1

    def _density(self):
        k = self.kern
        if self.skin > 0:  # over the Verlet list of the grid stage
            if self.near.shape[1] < self.nbr.shape[1]:  # the Verlet list grew
                self.near = np.zeros_like(self.nbr)
            k.parallel_list_density(
                self.x, self.rho, self.p, self.P, self.nbr, self.nbr_count, self.near, self.near_count, True
            )
        else:
            self._search_density()
        if self.mirror and not self.continuity:
            self._add_ghosts(self.P, DENSITY)  # and the EOS again
        if self.extrapolated:  # the walls' pressures from the fluid's, before the forces
            k.parallel_wall_state(
                self.x, self.rho, self.p, self._forces_params(), *self._pairs(), self.ids, self.n_fluid
            )

    def _search_density(self):
        """Density and pressure, and the neighbour list (within h) found on the way."""
        k = self.kern
        grid = (self.hash_id, self.layout)
        while True:
            table = (self.mask, self.start, self.cells, self.nbr, self.nbr_count)
            if self.by_cell:
                k.parallel_density_cells(
                    self.x,
                    self.xs,
                    self.rho,
                    self.p,
                    self.P,
                    self.hash_id,
                    self.cells_layout,
                    *table[1:],
                    SEARCH_SHARED,
                )
            else:
                k.parallel_density(self.x, self.rho, self.p, self.P, *grid, *table)
            most = int(self.nbr_count.max())
            if most < self.nbr.shape[1]:  # the last slot is scratch for non-neighbours
                break
            # the list overflowed: grow it and redo the pass (rare: it only grows)
            self.nbr = np.zeros((self.n_total, max(most + 8, 2 * self.nbr.shape[1])), np.int32)

    def _pairs(self):
        """The neighbour list the force passes read: every pair 0 < r < h (of a Verlet
        list, its pairs within h that the density pass found)."""
        return (self.near, self.near_count) if self.skin > 0 else (self.nbr, self.nbr_count)

    def _add_ghosts(self, P, what):
        """Mirror walls: the ghosts' share of ``what``, walked around each particle's
        images in the key-sorted data (buckets start[key] .. start[key + 1])."""
        verlet = self.skin > 0
        layout, cell = (self.list_layout, self.list_cell) if verlet else (self.layout, self.P.h)
        table = Table(
            self.hash_id,
            layout,
            self.mask,
            self.cells,
            self.cells,
            self.start,
            self.start,
            1,
            False,
            cell,
            self.ids,
            self.n_fluid,
        )
        self.kern.parallel_add_ghosts(self.x, self.v, self.rho, self.p, self.acc, self.drho, P, table, what)

    def _forces(self):
        P = self._forces_params()
        k = self.kern
        if self.no_slip_walls:
            k.parallel_wall_velocity(self.x, self.v, P, *self._pairs(), self.ids, self.n_fluid)
        k.parallel_forces(
            self.x,
            self.v,
            self.rho,
            self.p,
            self.acc,
            self.drho,
            P,
            *self._pairs(),
            self.ids,
            self.n_fluid,
            self.chunks,
        )
        if self.mirror:
            self._add_ghosts(P, PRESSURE)
            self._add_ghosts(P, VISCOSITY)

    def _integrate(self):
        P = self._integrate_params()
        k = self.kern
        if not self.continuity:
            k.parallel_integrate(self.x, self.v, self.acc, self.ids, self.n_fluid, P)
            return
        k.parallel_kick(self.v, self.acc, self.ids, self.n_fluid, P)
        k.parallel_continuity(self.x, self.v, self.drho, P, *self._pairs(), self.ids, self.n_fluid)
        if self.mirror:
            self._add_ghosts(P, CONTINUITY_RATE)
        k.parallel_drift(self.x, self.v, self.rho, self.drho, self.ids, self.n_fluid, P)

    def _eos(self) -> None:
        self.kern.parallel_eos(self.rho, self.p, self.P)

    def _state_all(self) -> State:
        self._evaluate()
        return State(*in_particle_order(self.ids, self.x, self.v, self.rho, self.p))

    def neighbours_mean(self) -> float:
        return float(self._pairs()[1][self.ids < self.n_fluid].mean())

    def neighbour_lists(self) -> list[np.ndarray]:
        """Neighbours (0 < r < h) of every particle from the last density pass, particle order
        (of a Verlet list, the pairs within h at the current positions)."""
        lists = [None] * self.n_total
        near, count = self._pairs()
        for s in range(self.n_total):
            lists[self.ids[s]] = np.sort(self.ids[near[s, : count[s]]])
        return lists
