"""sphbench core: one SPH algorithm (Müller et al. 2003, as adjusted by Moraitou 2026),
CPU drivers in Numba and GPU drivers in Taichi, all computing the same thing."""

from sph_core.sim.drivers import DRIVERS, availability, make_driver
from sph_core.sim.scene import Scene

__version__ = "0.1.0"
__all__ = ["Scene", "DRIVERS", "make_driver", "availability", "__version__"]
