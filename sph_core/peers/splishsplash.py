"""SPlisHSPlasH (the ``pysplishsplash`` wheel, C++ with OpenMP) on our scenes.

Translation of a :class:`~sph_core.sim.scene.Scene` into a SPlisHSPlasH scene file
(:func:`scene_config`): the same initial particles (our lattice with its jitter, as a
Houdini ASCII ``.geo`` particle file), particle radius r = spacing / 2 (their support
radius is 4 r = 2 spacings, so only scenes with h = 2 spacings match exactly), rest
density, gravity, kinematic viscosity mu / rho0 (their "standard" viscosity, free slip
at the walls), the EOS (WCSPH: p = B ((rho/rho0)^gamma - 1) with B = rho0 k for the
linear and clamped EOS, gamma = 1, and B = rho0 k / 7, gamma = 7 for Tait, so c^2 = k
either way) and the time step.  What cannot be matched is listed with the run.

The walls are the box as a closed mesh sampled with boundary particles (Akinci et al.
2012).  Their fluid rests about a particle diameter from those boundary particles, not
half a spacing as at our walls: at our gap, and still with the faces moved out by half a
spacing (one diameter), the first steps find an overdensity next to the walls and throw
the water up; :data:`WALL_SHIFT` is the smallest shift tried at which the walls add none
(the tank is then 2 WALL_SHIFT spacings wider; ``tests/test_peers.py``'s real run fails
at half a spacing).

A run (:func:`run`) starts its own process (the bindings cannot be stepped from
outside: ``step()`` segfaults) with the system's GL dispatch library preloaded (the
wheel's own copy crashes ``import pysplishsplash`` on Linux) and OMP_NUM_THREADS set,
reads the simulator's own timers from its log (``Average time: SimStep``) and its VTK
exports (legacy binary, big-endian float32) back into our state arrays, in our
particle order (their ``id`` field).
"""

from __future__ import annotations

import functools
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np

from sph_core.sim import model as _model
from sph_core.sim.drivers.base import State
from sph_core.sim.scene import Scene

PACKAGE = "pysplishsplash"
PINNED = "2.19.0"
METHODS = {"wcsph": 0, "dfsph": 4}  # Configuration.simulationMethod
BOUNDARY_AKINCI2012 = 0  # Configuration.boundaryHandlingMethod
VISCOSITY_STANDARD = 1  # Materials[].viscosityMethod
CFL_NONE, CFL_STANDARD = 0, 1  # Configuration.cflMethod
WALL_SHIFT = 0.6  # faces moved out by this many spacings
ATTRIBUTES = "id;velocity;density;pressure;p / rho^2"
_GL_DISPATCH = "libGLdispatch.so.0"


class PeerUnavailable(RuntimeError):
    """The peer cannot run on this machine (not installed, or it cannot start)."""


# ------------------------------------------------------------------ availability
def gl_dispatch_library() -> str | None:
    """Path of the system's ``libGLdispatch.so.0`` (Linux), or None."""
    try:
        out = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True, timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""
    for line in out.splitlines():
        if line.strip().startswith(_GL_DISPATCH) and "=>" in line:
            path = line.split("=>", 1)[1].strip()
            if os.path.exists(path):
                return path
    for folder in ("/lib/x86_64-linux-gnu", "/usr/lib/x86_64-linux-gnu", "/usr/lib64", "/usr/lib"):
        path = os.path.join(folder, _GL_DISPATCH)
        if os.path.exists(path):
            return path
    return None


def version() -> str | None:
    try:
        return metadata.version(PACKAGE)
    except metadata.PackageNotFoundError:
        return None


def _env(threads: int) -> dict:
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    if sys.platform.startswith("linux"):
        lib = gl_dispatch_library()
        if lib:
            env["LD_PRELOAD"] = " ".join(p for p in (lib, env.get("LD_PRELOAD", "")) if p)
    return env


@functools.lru_cache(maxsize=1)
def availability() -> tuple[bool, str]:
    """(available, reason): installed, and ``import pysplishsplash`` works in a child
    process with the preload (probed once per process)."""
    if importlib.util.find_spec(PACKAGE) is None:
        return False, f'{PACKAGE} is not installed (pip install -e ".[peers]")'
    if sys.platform.startswith("linux") and gl_dispatch_library() is None:
        return False, (
            f"no system {_GL_DISPATCH} to preload (the wheel's own copy crashes "
            "its import on Linux): install libglvnd (e.g. apt-get install libglvnd0)"
        )
    failed = child_import(PACKAGE, f"import {PACKAGE}", env=_env(1))
    if failed:
        return False, failed
    return True, available_note(PACKAGE, version(), PINNED)


def child_import(package: str, statement: str, env: dict | None = None, timeout_s: float = 300.0) -> str | None:
    """Run ``statement`` (an import of ``package``) in a child Python process, so a crash
    of a compiled extension cannot take this one down: None where it worked, else why
    not, in one line."""
    try:
        probe = subprocess.run(
            [sys.executable, "-c", statement], env=env, capture_output=True, text=True, timeout=timeout_s
        )
    except (OSError, subprocess.SubprocessError) as exc:
        return f"import {package} could not be probed: {exc}"
    if probe.returncode != 0:
        last = (probe.stderr.strip().splitlines() or ["no message"])[-1]
        return f"{statement} failed (exit {probe.returncode}): {last}"
    return None


def available_note(package: str, installed: str | None, pinned: str) -> str:
    """The reason :func:`availability` gives for an available peer: its version, and the
    suite's pin where they differ."""
    other = "" if installed == pinned else f"; the suite pins {pinned}"
    return f"available ({package} {installed}{other})"


def default_threads() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


# ------------------------------------------------------------------ the scene file
def write_geo(path: str, x: np.ndarray) -> None:
    """Particle positions as a Houdini ASCII geometry file (partio's ``.geo`` reader,
    which SPlisHSPlasH loads for a ``FluidModels`` entry): zero initial velocity."""
    with open(path, "w") as f:
        f.write(
            f"PGEOMETRY V5\nNPoints {len(x)} NPrims 0\nNPointGroups 0 NPrimGroups 0\n"
            "NPointAttrib 1 NVertexAttrib 0 NPrimAttrib 0 NAttrib 0\n"
            "PointAttrib\nvelocity 3 vector 0 0 0\n"
        )
        np.savetxt(f, np.asarray(x, np.float64), fmt="%.9g %.9g %.9g 1 ( 0 0 0 )")
        f.write("beginExtra\nendExtra\n")


def read_geo(path: str) -> np.ndarray:
    """Positions of a ``.geo`` file written by :func:`write_geo`, shape (n, 3)."""
    with open(path) as f:
        lines = f.read().splitlines()
    n = int(lines[1].split()[1])
    start = lines.index("velocity 3 vector 0 0 0") + 1
    rows = [line.split()[:3] for line in lines[start : start + n]]
    return np.array(rows, dtype=np.float64).reshape(n, 3)


def write_box_obj(path: str, lo, hi) -> None:
    """The closed box [lo, hi] as a triangle mesh (outward counter-clockwise faces)."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0), (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    faces = [
        (1, 4, 3),
        (1, 3, 2),
        (5, 6, 7),
        (5, 7, 8),
        (1, 2, 6),
        (1, 6, 5),
        (4, 8, 7),
        (4, 7, 3),
        (1, 5, 8),
        (1, 8, 4),
        (2, 3, 7),
        (2, 7, 6),
    ]
    with open(path, "w") as f:
        f.writelines(f"v {a:.9g} {b:.9g} {c:.9g}\n" for a, b, c in v)
        f.writelines(f"f {a} {b} {c}\n" for a, b, c in faces)


def wall_box(scene: Scene) -> tuple[tuple, tuple]:
    """The peer's wall mesh: our box with every face moved out by WALL_SHIFT spacings."""
    pad = WALL_SHIFT * scene.spacing
    return (tuple(c - pad for c in scene.box_min), tuple(c + pad for c in scene.box_max))


def obstacle_boxes(scene: Scene) -> list[tuple[tuple, tuple]]:
    """The peer's obstacle meshes: each of our obstacles with its free faces moved in by
    WALL_SHIFT spacings (the container's faces move out by as much, so the fluid rests as
    near our faces at both), and a face that lies on a container face moved out to the
    container's mesh instead (a box standing on the floor stays closed underneath)."""
    pad = WALL_SHIFT * scene.spacing
    out = []
    for lo, hi in scene.obstacles:
        new_lo, new_hi = [], []
        for a in range(3):
            on_lo = np.isclose(lo[a], scene.box_min[a], rtol=0.0, atol=1e-9)
            on_hi = np.isclose(hi[a], scene.box_max[a], rtol=0.0, atol=1e-9)
            new_lo.append(float(lo[a] - pad if on_lo else lo[a] + pad))
            new_hi.append(float(hi[a] + pad if on_hi else hi[a] - pad))
        if any(h <= low for low, h in zip(new_lo, new_hi)):
            raise ValueError(
                f"obstacle {lo}-{hi} is thinner than 2 x {WALL_SHIFT:g} spacings: no peer mesh for it at "
                f"spacing {scene.spacing:g} m"
            )
        out.append((tuple(new_lo), tuple(new_hi)))
    return out


def peer_scene(scene: Scene) -> Scene:
    """The scene our divergence checks should see for a peer: the peer's wider walls."""
    lo, hi = wall_box(scene)
    return scene.replace(box_min=lo, box_max=hi)


def judged(scene: Scene, state: State) -> tuple[Scene, State]:
    """The (scene, state) our divergence checks should see for a peer frame:
    :func:`peer_scene`, and p = 0 where the peer exports no pressure."""
    if not np.isfinite(state.p).any():
        state = State(state.x, state.v, state.rho, np.zeros_like(state.rho))
    return peer_scene(scene), state


def fixed_dt(scene: Scene) -> float:
    """The fixed step a weakly compressible peer takes: the scene's dt when fixed; for an
    adaptive scene the smallest of its CFL, viscous and force bounds at the scene's speed
    scale (``sweep.predicted_bounds``) times its cfl factor, capped at ``scene.dt``."""
    if scene.dt_mode == "fixed":
        return scene.dt
    from sph_core.study.sweep import predicted_bounds

    return min(scene.dt, scene.cfl * min(predicted_bounds(scene).values()))


def scene_config(
    scene: Scene,
    method: str,
    fluid_file: str,
    box_file: str,
    export_fps: float,
    obstacle_files: tuple = (),
    fixed_step: bool = False,
) -> tuple[dict, list[str]]:
    """The SPlisHSPlasH scene (a JSON-ready dict) for ``scene`` and ``method``, and the
    list of what could not be matched, each a sentence.

    ``obstacle_files``: one mesh per obstacle of the scene (:func:`obstacle_boxes`), each a
    fixed rigid body sampled with boundary particles like the walls.  ``fixed_step``:
    DFSPH on an adaptive scene takes the scene's largest step ``scene.dt`` fixed instead of
    its CFL step, so that its frames carry a pressure (:func:`to_state`); WCSPH's step is
    fixed either way (:func:`fixed_dt`)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {list(METHODS)}, got {method!r}")
    if not export_fps > 0:
        raise ValueError(f"export_fps must be > 0, got {export_fps}")
    if len(obstacle_files) != len(scene.obstacles):
        raise ValueError(f"obstacle_files: {len(obstacle_files)} meshes for {len(scene.obstacles)} obstacles")
    r = 0.5 * scene.spacing
    unmatched = []
    if not np.isclose(scene.h, 4 * r, rtol=1e-9):
        unmatched.append(
            f"support radius: theirs 4 r = 2 spacings = {4 * r:.6g} m, ours h = "
            f"{scene.h:.6g} m ({scene.h / scene.spacing:.3g} spacings)"
        )
    unmatched.append(f"kernel: their cubic spline, ours {scene.kernel}")
    unmatched.append(
        f"particle mass: theirs 0.8 rho0 (2 r)^3 = {0.8 * scene.rho0 * (2 * r) ** 3:.6g} kg, "
        f"ours {scene.mass:.6g} kg (lattice-calibrated)"
    )
    unmatched.append(
        f"walls: boundary particles (Akinci 2012) on the box faces, each moved out by "
        f"{WALL_SHIFT:g} spacing; ours: {scene.boundary}"
    )
    ours = _model.resolve(scene)
    if not ours.flag("MIRROR") and scene.damping != 1.0:
        unmatched.append(f"wall restitution: none at their walls, ours keeps {scene.damping:g} of the normal speed")
    if scene.gravity_ramp_s > 0:
        unmatched.append(f"gravity ramp: theirs none, ours {scene.gravity_ramp_s:g} s")
    if ours.flag("ARTIFICIAL_VISCOSITY"):
        unmatched.append(
            f"viscosity: their standard (physical) viscosity nu = mu/rho0, ours "
            f"{scene.viscosity} (alpha {scene.alpha:g})"
        )
    if scene.wall_slip != _model.CONCEPTS["wall_slip"].default:
        unmatched.append("wall slip: theirs free (no boundary viscosity), ours no-slip")
    if ours.flag("CONTINUITY") or ours.flag("DIFFUSION"):
        unmatched.append(f"density: their summation, ours {scene.density} with {scene.diffusion} diffusion")
    config = {
        "particleRadius": r,
        "simulationMethod": METHODS[method],
        "gravitation": list(scene.gravity),
        "boundaryHandlingMethod": BOUNDARY_AKINCI2012,
        "enableVTKExport": True,
        "enablePartioExport": False,
        "dataExportFPS": export_fps,
        "particleAttributes": ATTRIBUTES,
        "numberOfStepsPerRenderUpdate": 1,
    }
    if method == "wcsph":
        gamma = ours.flags()["EOS_GAMMA"]  # p = B ((rho/rho0)^gamma - 1), B = rho0 k / gamma
        config["WCSPH"] = {"stiffness": scene.rho0 * scene.k / float(gamma), "exponent": gamma}
        coefficients = ours.coefficients(scene)
        if gamma == 1 and coefficients["p_min"] < 0:
            unmatched.append("EOS: their WCSPH clamps rho >= rho0 (p >= 0); ours is linear")
        if coefficients.get("p_background", 0.0):
            unmatched.append(f"EOS: theirs has no background pressure, ours {coefficients['p_background']:g} Pa")
        config.update(timeStepSize=fixed_dt(scene), cflMethod=CFL_NONE)
        if scene.dt_mode != "fixed":
            unmatched.append(
                f"time step: theirs fixed at {fixed_dt(scene):.4g} s (our bounds at the "
                "scene's speed scale), ours adaptive"
            )
    else:
        unmatched.append("pressure: their divergence-free solver (default tolerances), no EOS; k unused")
        if scene.dt_mode == "fixed" or fixed_step:
            config.update(timeStepSize=scene.dt, cflMethod=CFL_NONE)
            if scene.dt_mode != "fixed":
                unmatched.append(f"time step: theirs fixed at {scene.dt:g} s (the scene's largest), ours adaptive")
        else:
            config.update(timeStepSize=scene.dt, cflMethod=CFL_STANDARD, cflFactor=1.0, cflMaxTimeStepSize=scene.dt)
            unmatched.append(
                f"time step: their CFL (factor 1, at most {scene.dt:g} s), ours adaptive with the acoustic bound"
            )
    if scene.obstacles:
        unmatched.append(
            "obstacles: boundary particles (Akinci 2012) on each box, its free faces moved in by "
            f"{WALL_SHIFT:g} spacing"
        )
    doc = {
        "Configuration": config,
        "Materials": [
            {
                "id": "Fluid",
                "density0": scene.rho0,
                "viscosityMethod": VISCOSITY_STANDARD,
                "Standard viscosity": {"viscosity": scene.mu / scene.rho0, "viscosityBoundary": 0.0},
            }
        ],
        "RigidBodies": [_rigid_body(box_file, wall=True)] + [_rigid_body(f, wall=False) for f in obstacle_files],
        "FluidModels": [{"id": "Fluid", "particleFile": fluid_file, "translation": [0, 0, 0], "scale": [1, 1, 1]}],
    }
    return doc, unmatched


def _rigid_body(geometry_file: str, wall: bool) -> dict:
    """A fixed rigid body of the scene file: the container (``wall``: its inside is the
    fluid's) or an obstacle."""
    return {
        "geometryFile": geometry_file,
        "translation": [0, 0, 0],
        "scale": [1, 1, 1],
        "rotationAxis": [1, 0, 0],
        "rotationAngle": 0,
        "isDynamic": False,
        "isWall": wall,
        "mapInvert": wall,
        "mapThickness": 0.0,
        "mapResolution": [20, 20, 20],
    }


# ------------------------------------------------------------------ reading back
def read_vtk(path: str) -> dict[str, np.ndarray]:
    """Arrays of a legacy binary VTK particle file as SPlisHSPlasH writes it: ``POINTS``
    (key ``x``), ``SCALARS`` and ``FIELD`` arrays by name (big-endian)."""
    with open(path, "rb") as f:
        b = f.read()
    pos, out, n = 0, {}, 0

    def line():
        nonlocal pos
        end = b.index(b"\n", pos)
        text = b[pos:end].decode("ascii", "replace")
        pos = end + 1
        return text

    def take(dtype, count, shape):
        nonlocal pos
        a = np.frombuffer(b, dtype, count, pos).reshape(shape).astype(dtype[1:])
        pos += a.nbytes
        return a

    if not line().startswith("# vtk DataFile"):
        raise ValueError(f"{path}: not a legacy VTK file")
    line()
    if line().strip() != "BINARY":
        raise ValueError(f"{path}: not a binary VTK file")
    while pos < len(b):
        words = line().split()
        if not words:
            continue
        key = words[0]
        if key == "POINTS":
            n = int(words[1])
            out["x"] = take(">f4" if words[2] == "float" else ">f8", 3 * n, (n, 3))
        elif key == "CELLS":
            pos += 4 * int(words[2])
        elif key == "CELL_TYPES":
            pos += 4 * int(words[1])
        elif key == "SCALARS":
            dtype = {"unsigned_int": ">u4", "int": ">i4", "float": ">f4", "double": ">f8"}[words[2]]
            line()  # LOOKUP_TABLE
            out[words[1]] = take(dtype, n, (n,))
        elif key == "FIELD":
            for _ in range(int(words[2])):
                name, comps, count, typ = line().split()
                comps, count = int(comps), int(count)
                a = take(">f4" if typ == "float" else ">f8", comps * count, (count, comps))
                out[name] = a[:, 0] if comps == 1 else a
                if b[pos : pos + 1] == b"\n":
                    pos += 1
    return out


def to_state(
    arrays: dict, method: str, n: int, dtype=np.float32, rho0: float | None = None, dt: float | None = None
) -> State:
    """A peer frame as our :class:`State`, in our particle order (their ``id``).

    WCSPH exports its EOS pressure.  DFSPH has no EOS; its pressure acceleration is
    -sum_b V_b (k_a + k_b) grad W with V_b = m_b / rho0, i.e. k = rho0 p / rho^2, and
    after each step it stores k dt^2 for the next warm start, which is what it exports
    (``p_/_rho^2``): p = exported rho^2 / (rho0 dt^2).  That needs the step's dt, known
    for a fixed step; with ``dt`` (or ``rho0``) None, p is NaN."""
    ids = arrays["id"].astype(np.int64)
    if len(ids) != n or not np.array_equal(np.sort(ids), np.arange(n)):
        raise ValueError(f"peer frame has {len(ids)} particles with ids not 0..{n - 1}")
    rho = arrays["density"]
    if method == "wcsph":
        p = arrays["pressure"]
    elif dt is not None and rho0 is not None:
        p = arrays["p_/_rho^2"].astype(np.float64) * rho.astype(np.float64) ** 2 / (rho0 * dt * dt)
    else:
        p = np.full(len(ids), np.nan)

    def order(a):
        out = np.empty_like(a, dtype=dtype)
        out[ids] = a
        return out

    return State(order(arrays["x"]), order(arrays["velocity"]), order(rho), order(p))


_TIMER = re.compile(r"^Average time: (.+?): ([-+\d.eE]+) ms$")
_SUM = re.compile(r"^Time sum: (.+?): ([-+\d.eE]+) ms$")
_NUMBER = re.compile(r"^(Average|Total) number: Time step size: ([-+\d.eE]+)$")


def parse_log(text: str) -> dict:
    """The simulator's counts and timers from its log: ``particles``, ``version``,
    ``timers_ms`` (averages per call), ``sums_ms``, ``dt_mean``, ``t_sim``."""
    out = {"timers_ms": {}, "sums_ms": {}, "particles": None, "version": None, "dt_mean": None, "t_sim": None}
    for raw in text.splitlines():
        line = raw.strip()
        if line.startswith("Number of fluid particles:"):
            out["particles"] = int(line.rsplit(":", 1)[1])
        elif line.startswith("SPlisHSPlasH version:"):
            out["version"] = line.rsplit(":", 1)[1].strip()
        elif m := _TIMER.match(line):
            out["timers_ms"][m.group(1)] = float(m.group(2))
        elif m := _SUM.match(line):
            out["sums_ms"][m.group(1)] = float(m.group(2))
        elif m := _NUMBER.match(line):
            out["dt_mean" if m.group(1) == "Average" else "t_sim"] = float(m.group(2))
    return out


# ------------------------------------------------------------------ a run
@dataclass
class PeerRun:
    """One peer run: its own timers, the states it exported (our order), and what
    could not be matched."""

    peer: str
    method: str
    version: str
    threads: int
    n: int
    steps: int
    t_sim: float
    dt_mean: float
    ms_per_step: float  # their SimStep timer, mean over every step
    step_total_ms: float  # their SimStep timer, sum over every step
    timers_ms: dict
    wall_s: float  # the whole child process, set-up included
    unmatched: list
    config: dict = field(repr=False)
    frames: list = field(repr=False, default_factory=list)  # [(t, State)]

    @property
    def final(self) -> State:
        return self.frames[-1][1]

    def neighbours_mean(self) -> float:
        """Mean fluid neighbours within their support radius 4 r in the last frame."""
        from scipy.spatial import cKDTree

        x = self.final.x.astype(np.float64)
        support = 4.0 * self.config["Configuration"]["particleRadius"]
        pairs = cKDTree(x).query_pairs(support, output_type="ndarray")
        return 2.0 * len(pairs) / len(x)

    def record(self) -> dict:
        """Everything but the frames, JSON-ready."""
        return {
            "peer": self.peer,
            "method": self.method,
            "version": self.version,
            "threads": self.threads,
            "n": self.n,
            "steps": self.steps,
            "t_sim": self.t_sim,
            "dt_mean": self.dt_mean,
            "ms_per_step": self.ms_per_step,
            "step_total_ms": self.step_total_ms,
            "timers_ms": self.timers_ms,
            "wall_s": self.wall_s,
            "unmatched": self.unmatched,
            "config": self.config,
        }


def run(
    scene: Scene,
    method: str,
    *,
    peer_name: str = "",
    t_end: float | None = None,
    steps: int | None = None,
    threads: int | None = None,
    export_fps: float | None = None,
    fixed_step: bool = False,
    on_frame: Callable[[float, State], None] | None = None,
    timeout_s: float = 3600.0,
    workdir: str | None = None,
) -> PeerRun:
    """Simulate ``scene`` with SPlisHSPlasH's ``method`` for ``t_end`` simulated seconds
    or ``steps`` fixed steps (exactly one); export frames ``export_fps`` times per
    simulated second (default: the first and the last only).

    Frame k (1-based) is taken at t = (k - 1) / export_fps, the first after the first
    step and the last at the end (to within a step).  DFSPH frames with an adaptive
    step carry no pressure (NaN: :func:`to_state`); ``fixed_step`` gives DFSPH the
    scene's ``dt`` fixed (:func:`scene_config`).  ``on_frame(t, state)``, when given, is
    called for every frame in order as it is read, and the run keeps the last frame only
    (a run probed every millisecond exports thousands).  ``PeerUnavailable`` when the peer
    cannot run here; ``RuntimeError`` with its log's last lines when the child process fails.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {list(METHODS)}, got {method!r}")
    if (t_end is None) == (steps is None):
        raise ValueError("give exactly one of t_end and steps")
    if threads is None:
        threads = default_threads()
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be a positive integer, got {threads!r}")
    ok, reason = availability()
    if not ok:
        raise PeerUnavailable(f"{peer_name or 'splishsplash'}: {reason}")
    owned = workdir is None
    work = tempfile.mkdtemp(prefix="sphbench-splishsplash-") if owned else workdir
    try:
        fluid, box = os.path.join(work, "fluid.geo"), os.path.join(work, "box.obj")
        x0, _ = scene.initial_state()
        write_geo(fluid, x0)
        write_box_obj(box, *wall_box(scene))
        solids = tuple(os.path.join(work, f"obstacle{i}.obj") for i in range(len(scene.obstacles)))
        for path, (lo, hi) in zip(solids, obstacle_boxes(scene)):
            write_box_obj(path, lo, hi)
        config = functools.partial(
            scene_config, scene, method, fluid, box, obstacle_files=solids, fixed_step=fixed_step
        )
        if steps is not None:
            if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
                raise ValueError(f"steps must be a positive integer, got {steps!r}")
            probe, _ = config(1.0)
            if probe["Configuration"]["cflMethod"] != CFL_NONE:
                raise ValueError("steps needs a fixed time step: give t_end for an adaptive scene")
            stop_at = (steps - 0.5) * probe["Configuration"]["timeStepSize"]
        else:
            if not t_end > 0:
                raise ValueError(f"t_end must be > 0, got {t_end}")
            probe, _ = config(1.0)
            stop_at = float(t_end)
            if probe["Configuration"]["cflMethod"] == CFL_NONE:  # exactly t_end / dt steps
                stop_at -= 0.5 * probe["Configuration"]["timeStepSize"]
        fps = export_fps if export_fps is not None else 1.0 / stop_at
        doc, unmatched = config(fps)
        fixed = doc["Configuration"]["timeStepSize"] if doc["Configuration"]["cflMethod"] == CFL_NONE else None
        scene_path = os.path.join(work, "scene.json")
        with open(scene_path, "w") as f:
            json.dump(doc, f, indent=1)
        out_dir = os.path.join(work, "out")
        cmd = [sys.executable, "-m", "sph_core.peers._splishsplash_worker", scene_path, out_dir, repr(stop_at)]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=_env(threads), cwd=work, capture_output=True, text=True, timeout=timeout_s)
        wall = time.perf_counter() - t0
        log = parse_log(proc.stdout)
        if proc.returncode != 0:
            tail = " | ".join((proc.stdout + proc.stderr).strip().splitlines()[-3:])
            raise RuntimeError(f"SPlisHSPlasH exited with {proc.returncode}: {tail}")
        if log["particles"] != scene.n:
            raise RuntimeError(f"SPlisHSPlasH loaded {log['particles']} particles, the scene has {scene.n}")
        vtk = os.path.join(out_dir, "vtk")
        names = sorted(
            (f for f in os.listdir(vtk) if f.startswith("ParticleData_Fluid_")),
            key=lambda f: int(f.rsplit("_", 1)[1].split(".")[0]),
        )
        if not names:
            raise RuntimeError("SPlisHSPlasH exported no particle data")
        frames = []
        t_sim = log["t_sim"]
        for k, name in enumerate(names):
            t = t_sim if k == len(names) - 1 else min(max(k / fps, log["dt_mean"]), t_sim)
            state = to_state(read_vtk(os.path.join(vtk, name)), method, scene.n, scene.dtype, rho0=scene.rho0, dt=fixed)
            if on_frame is not None:
                on_frame(t, state)
                frames = []
            frames.append((t, state))
        n_steps = int(round(t_sim / log["dt_mean"]))
        return PeerRun(
            peer=peer_name,
            method=method,
            version=version() or "unknown",
            threads=threads,
            n=scene.n,
            steps=n_steps,
            t_sim=t_sim,
            dt_mean=log["dt_mean"],
            ms_per_step=log["timers_ms"]["SimStep"],
            step_total_ms=log["sums_ms"]["SimStep"],
            timers_ms=log["timers_ms"],
            wall_s=wall,
            unmatched=unmatched,
            config=doc,
            frames=frames,
        )
    finally:
        if owned:
            shutil.rmtree(work, ignore_errors=True)
