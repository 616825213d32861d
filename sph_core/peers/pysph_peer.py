"""PySPH on its own SPHERIC Test 2, judged by our gauges and probes.

PySPH (Ramachandran et al. 2021, pip ``pysph``) ships this very case as
``pysph.examples.dam_break_3d``: WCSPH with Tait's EOS (c0 = 10 sqrt(2 g 0.55)), the
Wendland quintic kernel at h = 1.3 dx (support 2.6 dx), artificial viscosity alpha 0.25,
boundary particles that take part in the continuity equation, a predictor-corrector
integrator (two evaluations a step) with an adaptive step.  Its geometry is its own
(``pysph.examples._db_geometry.DamBreak3DGeometry``): the tank mirrored (the column at
x in (0, 1.228] of its frame, the box centred at x = 2.5 and y = 0, 0.16 long and 0.4
wide), its particles on a lattice of dx from the walls' layer; in the experiment's frame
its box face toward the water lies at x = 0.80 m, 2.45 cm upstream of the experiment's
0.8245 m at dx 0.04.  Its wall particles lie on the tank's planes and its fluid starts a
spacing above them: its bed, half-way between (:func:`bed_height`, as for our walls), is
our gauges' and probes' datum.  :func:`geometry` says how it differs;
:func:`probe_positions` puts our pressure probes on its own face as its particles make it
(:func:`box_as_seen`), where the sensors are mounted; the gauges stay where the
experiment has them.

:func:`run` runs the case as its authors wrote it, with our dx and end time, in a child
process (``sph_core.peers._pysph_worker``) that samples our :class:`~sph_core.sim.spheric.Probes`
on its fluid array after its steps (a ``post_step`` hook: no frame is written), with the
instrument of our scene at the same dx (our kernel and support radius), so every code is
read by the same gauge.  Its cost is the wall time of its steps measured around them, our
sampling taken off, its set-up and compilation left out (reported apart).
"""

from __future__ import annotations

import functools
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np

from sph_core.peers.splishsplash import PeerUnavailable, available_note, child_import, default_threads
from sph_core.sim import spheric
from sph_core.sim.drivers.base import State

PACKAGE = "pysph"
PINNED = "1.0b2"
TANK_LENGTH = 3.22  # m: their frame's x runs from the far wall, ours from the box's end
SCENES = ("spheric-test2",)  # it runs its own Test 2 and no other of our scenes


def version() -> str | None:
    try:
        return metadata.version(PACKAGE)
    except metadata.PackageNotFoundError:
        return None


def _compiler() -> str | None:
    return next((c for c in (os.environ.get("CC"), "cc", "gcc", "clang") if c and shutil.which(c)), None)


@functools.lru_cache(maxsize=1)
def availability() -> tuple[bool, str]:
    """(available, reason): installed, a C compiler on the PATH (PySPH compiles each case
    with Cython), and its Test 2 imports in a child process (probed once per process)."""
    if importlib.util.find_spec(PACKAGE) is None:
        return False, f'{PACKAGE} is not installed (pip install -e ".[peers]"; it builds from source: minutes)'
    if _compiler() is None:
        return False, "no C compiler on the PATH (PySPH compiles its equations with Cython)"
    failed = child_import(PACKAGE, "import pysph.examples.dam_break_3d")
    if failed:
        return False, failed
    return True, available_note(PACKAGE, version(), PINNED)


def to_our_frame(points, vector: bool = False, bed: float = 0.0) -> np.ndarray:
    """Points (or, ``vector``, velocities) of PySPH's Test 2 frame (x from the far wall
    toward the box, y across from the tank's middle, z up) in our scene's y-up frame:
    the experiment's (3.22 - x, y + 0.5, z - ``bed``), then
    :func:`sph_core.sim.spheric.to_scene`.  ``bed``: the height of its bed in its frame
    (:func:`bed_height`), our gauges' and probes' datum."""
    p = np.asarray(points, dtype=np.float64)
    if vector:
        exp = np.column_stack([-p[:, 0], p[:, 1], p[:, 2]])
    else:
        exp = np.column_stack([TANK_LENGTH - p[:, 0], p[:, 1] + 0.5 * spheric.TANK[1], p[:, 2] - bed])
    return exp[:, [0, 2, 1]]


def bed_height(fluid_z, wall_z) -> float:
    """Where PySPH's bed lies in its frame (m): half-way between its fluid's lowest layer
    and the highest wall layer beneath it, the rule our own walls follow (their first
    layer half a spacing below the floor, the fluid's half a spacing above).  Its walls'
    particles lie on the tank's planes and its fluid starts a spacing above them, so its
    bed is half a spacing above its floor's plane, z = dx / 2."""
    fluid_z = np.asarray(fluid_z, dtype=np.float64)
    wall_z = np.asarray(wall_z, dtype=np.float64)
    lowest = fluid_z.min()
    below = wall_z[wall_z < lowest]
    if not len(below):
        raise ValueError("no wall layer lies below PySPH's fluid")
    return float(0.5 * (lowest + below.max()))


def their_box(geom) -> tuple[tuple, tuple]:
    """PySPH's box as its geometry names it, in the experiment's frame (x along the tank
    from the box's end, y across, z up): ((x0, y0, z0), (x1, y1, z1)) from its centre and
    sizes.  Its particles fill it on the lattice: :func:`box_as_seen` is the box they make."""
    cx, cy = float(geom.obstacle_center_x), float(geom.obstacle_center_y)
    half_l, half_w = 0.5 * float(geom.obstacle_length), 0.5 * float(geom.obstacle_width)
    lo = (TANK_LENGTH - (cx + half_l), cy - half_w + 0.5, 0.0)
    hi = (TANK_LENGTH - (cx - half_l), cy + half_w + 0.5, float(geom.obstacle_height))
    return lo, hi


def box_as_seen(obstacle, dx: float) -> tuple[tuple, tuple]:
    """The box PySPH's obstacle particles ``obstacle`` (M, 3, our frame) make, as its fluid
    sees it, in the experiment's frame: each face half a spacing beyond its outer layer
    (the rule of :func:`bed_height`), its foot on the bed."""
    exp = np.asarray(obstacle, dtype=np.float64)[:, [0, 2, 1]]
    lo, hi = exp.min(axis=0) - 0.5 * dx, exp.max(axis=0) + 0.5 * dx
    return (float(lo[0]), float(lo[1]), 0.0), (float(hi[0]), float(hi[1]), float(hi[2]))


def probe_positions(box) -> dict:
    """Our probes P1..P4 on PySPH's own box face toward the water (``box``:
    :func:`box_as_seen` or :func:`their_box`; its x; the sensors' y and heights above the
    bed as in the experiment)."""
    face = box[1][0]
    return {name: (face, y, z) for name, (_, y, z) in spheric.PROBES.items()}


def geometry(geom, dx: float, x0, box=None, bed: float = 0.0) -> dict:
    """How PySPH's Test 2 is built at ``dx``, against the experiment (m, the experiment's
    frame): its box as its particles make it (``box``, :func:`box_as_seen`; default the box
    its geometry names) and the offsets of its faces, its bed's height above its floor's
    plane, and its initial fluid ``x0`` (our frame) as the cells of dx around its
    particles: the column's faces, depth and volume."""
    lo, hi = their_box(geom) if box is None else box
    elo, ehi = spheric.BOX
    x0 = np.asarray(x0, dtype=np.float64)
    low, high = x0.min(axis=0) - 0.5 * dx, x0.max(axis=0) + 0.5 * dx  # our frame: x, y up, z across
    return {
        "box": [list(lo), list(hi)],
        "box_named": [list(c) for c in their_box(geom)],
        "box_face_x": hi[0],
        "box_face_offset_m": hi[0] - ehi[0],  # negative: upstream of the experiment's face
        "box_back_offset_m": lo[0] - elo[0],
        "box_width_m": hi[1] - lo[1],
        "box_height_m": hi[2],
        "experiment_box_width_m": ehi[1] - elo[1],
        "bed_above_floor_plane_m": float(bed),
        "fluid_front_x": float(low[0]),
        "fluid_depth_m": float(high[1]),
        "fluid_width_m": float(high[2] - low[2]),
        "fluid_volume_m3": len(x0) * dx**3,
        "experiment_volume_m3": 1.228 * 1.0 * 0.55,
        "support_radius_m": 2.0 * 1.3 * dx,  # Wendland quintic: 2 h, h = 1.3 dx
    }


@dataclass
class PysphRun:
    """One run of PySPH's Test 2: its own counts and geometry, our probes' series, the
    timings, the final fluid state in our frame and the divergence reason (None)."""

    peer: str
    version: str
    threads: int
    dx: float
    n: int
    n_wall: int
    steps: int
    t_sim: float
    steps_s: float  # the wall time of its steps, first to last, our sampling taken off
    sampling_s: float
    wall_s: float  # the child process's run, set-up and compilation included
    geometry: dict
    reason: str | None
    final: State = field(repr=False)
    series_: dict = field(repr=False)

    @property
    def dt_mean(self) -> float:
        return self.t_sim / max(self.steps, 1)

    @property
    def step_total_ms(self) -> float:
        return 1e3 * self.steps_s

    def series(self) -> dict:
        return self.series_

    def neighbours_mean(self) -> float:
        """Mean fluid neighbours within its support radius 2.6 dx in the final state."""
        from scipy.spatial import cKDTree

        pairs = cKDTree(self.final.x).query_pairs(self.geometry["support_radius_m"], output_type="ndarray")
        return 2.0 * len(pairs) / max(len(self.final.x), 1)

    def record(self) -> dict:
        return {
            "peer": self.peer,
            "method": "wcsph (its own dam_break_3d)",
            "version": self.version,
            "threads": self.threads,
            "dx": self.dx,
            "n": self.n,
            "n_wall": self.n_wall,
            "steps": self.steps,
            "t_sim": self.t_sim,
            "dt_mean": self.dt_mean,
            "steps_s": self.steps_s,
            "sampling_s": self.sampling_s,
            "wall_s": self.wall_s,
            "ms_per_step": 1e3 * self.steps_s / max(self.steps, 1),
            "geometry": self.geometry,
            "options": {"openmp": True, "tf": self.t_sim, "dx": self.dx, "disable_output": True},
        }


def run(
    scene,
    method: str = "wcsph",
    *,
    peer_name: str = "pysph-wcsph",
    t_end: float,
    threads: int | None = None,
    every_s: float = 0.001,
    timeout_s: float = 6 * 3600.0,
    workdir: str | None = None,
    **_ignored,
) -> PysphRun:
    """PySPH's own Test 2 at ``scene``'s dx (our ``spheric-test2`` scene: its spacing is
    the dx; nothing else of it is used) to ``t_end`` s on ``threads`` OpenMP threads, our
    probes every ``every_s`` s.  ``PeerUnavailable`` where it cannot run here;
    ``RuntimeError`` with the child's last lines where it fails."""
    if tuple(scene.box_max) != spheric.to_scene(spheric.TANK) or not scene.obstacles:  # its tank and box
        raise ValueError(f"{peer_name} runs its own SPHERIC Test 2 only, not {scene.name!r}")
    if method != "wcsph":
        raise ValueError(f"method must be 'wcsph', got {method!r}")
    if not t_end > 0:
        raise ValueError(f"t_end must be > 0, got {t_end}")
    threads = default_threads() if threads is None else threads
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be a positive integer, got {threads!r}")
    ok, reason = availability()
    if not ok:
        raise PeerUnavailable(f"{peer_name}: {reason}")
    dx = float(scene.spacing)
    owned = workdir is None
    work = tempfile.mkdtemp(prefix="sphbench-pysph-") if owned else workdir
    try:
        cmd = [sys.executable, "-m", "sph_core.peers._pysph_worker", work, repr(dx), repr(float(t_end))]
        cmd += [repr(float(every_s)), "--openmp"]
        env = dict(os.environ, OMP_NUM_THREADS=str(threads))
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, cwd=work, capture_output=True, text=True, timeout=timeout_s)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            tail = " | ".join((proc.stdout + proc.stderr).strip().splitlines()[-3:])
            raise RuntimeError(f"PySPH exited with {proc.returncode}: {tail}")
        with open(os.path.join(work, "run.json")) as f:
            info = json.load(f)
        with np.load(os.path.join(work, "probes.npz")) as z:
            rows, columns = z["rows"], [str(c) for c in z["columns"]]
            final = State(z["x"], z["v"], z["rho"], z["p"])
        series = {name: rows[:, i].copy() for i, name in enumerate(columns)}
        series["snapshots"] = {float(k): v for k, v in info["snapshots"].items()}
        counts = info["counts"]
        return PysphRun(
            peer=peer_name,
            version=version() or "unknown",
            threads=threads,
            dx=dx,
            n=int(counts.get("fluid", 0)),
            n_wall=int(sum(v for k, v in counts.items() if k != "fluid")),
            steps=int(info["steps"]),
            t_sim=float(info["t_sim"]),
            steps_s=float(info["steps_s"]),
            sampling_s=float(info["sampling_s"]),
            wall_s=wall,
            geometry=info["geometry"],
            reason=info["reason"],
            final=final,
            series_=series,
        )
    finally:
        if owned:
            shutil.rmtree(work, ignore_errors=True)
