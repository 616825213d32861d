"""The published figures the report compares with, shipped in ``analysis/data/``.

* Moraitou (2026), "GPU-accelerated fluid simulation using SPH", bachelor thesis,
  University of Skövde: Tables 1-2 (``thesis_tables.csv``) and the speedups of its
  Figure 12 (``thesis_speedup.csv``).
* Hrytsyshyn, Venherskyi, Trushevskyi, Terletskyi (2023), "Smoothed Particle
  Hydrodynamics Implementation Using Compute Shaders", IEEE ELIT 2023,
  doi:10.1109/ELIT61488.2023.10310973: headline figures (``published_figures.csv``).
* DualSPHysics on SPHERIC Test 2 on one GPU, from the logs of the public benchmark
  tomashalada/sph-benchmarks (``spheric_test2_anchors.csv``): anchors for the Test 2
  speed table, labelled as theirs.

Each CSV carries its citation in ``#`` comment lines.
"""

from __future__ import annotations

from importlib import resources

import pandas as pd


def _read(name: str) -> pd.DataFrame:
    with resources.files("analysis.data").joinpath(name).open() as f:
        return pd.read_csv(f, comment="#")


def citation(name: str) -> str:
    """The comment lines of a shipped CSV (its source and hardware)."""
    with resources.files("analysis.data").joinpath(name).open() as f:
        return " ".join(line[1:].strip() for line in f if line.startswith("#"))


def thesis_tables() -> pd.DataFrame:
    """implementation (cpu/gpu), particles, mean_ms, min_ms, max_ms."""
    return _read("thesis_tables.csv")


def thesis_speedup() -> pd.DataFrame:
    return _read("thesis_speedup.csv")


def published_figures() -> pd.DataFrame:
    return _read("published_figures.csv")


def spheric_anchors() -> pd.DataFrame:
    """code, gpu, dx_m, fluid, wall, steps, sim_s, runtime_s, ms_per_step, s_per_sim_s."""
    return _read("spheric_test2_anchors.csv")
