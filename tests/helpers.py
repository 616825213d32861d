"""Test helpers: scenes for random particle clouds, random states, the relative error, and
asv results files.

Imported by the tests as ``from helpers import ...`` (pytest puts tests/ on sys.path).
"""

import json

import numpy as np

from sph_core.sim.scene import Scene


def cloud_scene(n=1000, precision="f64", hash="prime", table_size=0, box=(-3.0, 3.0), gravity=(0.0, -9.81, 0.0), **kw):
    """A box around the origin (negative coordinates included) for random clouds.

    The lattice fields only make the scene valid; tests set random states.
    """
    lo, hi = box
    m = int(np.ceil(n ** (1 / 3))) + 1
    params = dict(
        name="cloud",
        n=n,
        h=1.0,
        mass=600.0,
        rho0=1000.0,
        k=1.0e4,
        mu=1.0e3,
        dt=0.005,
        gravity=gravity,
        box_min=(lo,) * 3,
        box_max=(hi,) * 3,
        box_velocity=(0.0, 0.0, 0.0),
        damping=0.5,
        offset=0.001,
        spacing_factor=0.01,
        jitter=0.0,
        seed=0,
        block_min=(lo + 0.1,) * 3,
        block_counts=(m, m, m),
        precision=precision,
        hash=hash,
        table_size=table_size,
    )
    params.update(kw)
    return Scene(**params)


def random_state(scene, seed=1, speed=1.0, margin=0.2):
    rng = np.random.default_rng(seed)
    lo = np.array(scene.box_min) + margin
    hi = np.array(scene.box_max) - margin
    x = rng.uniform(lo, hi, size=(scene.n, 3))
    v = rng.normal(scale=speed, size=(scene.n, 3))
    return x, v


def rel_err(a, b):
    """max |a - b| / max |b|: the error relative to the field's scale."""
    b = np.asarray(b, dtype=np.float64)
    return float(np.max(np.abs(np.asarray(a, dtype=np.float64) - b)) / np.max(np.abs(b)))


def write_asv_results(path, commit: str, date: float, results: dict, env_name: str = "existing") -> None:
    """An asv results file (version 2, columns result and params) at ``path``:
    ``results`` maps a benchmark's name to its [results, params] pair."""
    data = {
        "version": 2,
        "commit_hash": commit,
        "date": date,
        "env_name": env_name,
        "result_columns": ["result", "params"],
        "params": {},
        "results": results,
    }
    path.write_text(json.dumps(data))
