"""Accuracy as tracked values: a commit that gets faster by getting wrong shows in the
history beside the timings.  Two small validation cases (the sweep's own ``run_case``),
run once per asv run in ``setup_cache``."""

import tempfile

from sph_core.study.sweep import run_case

CASES = {
    "dam-break": {
        "sweep": "asv",
        "scene": "dam-break",
        "driver": "numba-parallel",
        "t_end": 0.17,
        "params": {"resolution": 8},
    },
    "hydrostatic": {
        "sweep": "asv",
        "scene": "hydrostatic",
        "driver": "numba-parallel",
        "t_end": 2.0,
        "params": {"n": 1000},
    },
}


class Validation:
    timeout = 900

    def setup_cache(self):
        with tempfile.TemporaryDirectory() as tmp:
            return {name: run_case(case, tmp) for name, case in CASES.items()}

    def _error(self, cache, name):
        rec = cache[name]
        if rec["status"] != "ok":  # stored as failed, with the reason in asv's output
            raise RuntimeError(f"{name}: {rec['status']}: {rec.get('reason') or rec.get('error_message')}")
        return rec["error"]

    def track_dam_break_front_rms(self, cache):
        return self._error(cache, "dam-break")

    track_dam_break_front_rms.unit = "body-front RMS vs the shifted experiment, T in [1, 3] (a)"

    def track_hydrostatic_pressure_error(self, cache):
        return self._error(cache, "hydrostatic")

    track_hydrostatic_pressure_error.unit = "per-particle median |p - rho0 g d| / (rho0 g H)"

    def track_hydrostatic_profile_error(self, cache):
        self._error(cache, "hydrostatic")
        return cache["hydrostatic"]["metrics"]["profile_error"]

    track_hydrostatic_profile_error.unit = "layer-averaged pressure RMS / (rho0 g H)"

    def track_hydrostatic_gradient_error(self, cache):
        self._error(cache, "hydrostatic")
        return cache["hydrostatic"]["metrics"]["gradient_error"]

    track_hydrostatic_gradient_error.unit = "(dp/d depth) / (rho0 g) - 1"

    def track_dam_break_cost(self, cache):
        return cache["dam-break"].get("cost_ms_per_sim_s")

    track_dam_break_cost.unit = "ms wall per simulated s"
