"""Placeholders of the compile-time flags the options set (``Option.flags``).

The drivers' kernels read the flags as globals of the namespace each model is compiled
in (:func:`sph_core.sim.model.namespace`), where the model's values replace these.  The
drivers import them so that a linter can check every other name; a test keeps this list
equal to the flags of the registry.
"""

ARTIFICIAL_VISCOSITY = 0
CONTINUITY = 0
DIFFUSION = 0
EOS_GAMMA = 1
EXTRAPOLATED_WALLS = 0
GHOST_VELOCITY = 0
HYDRO_GHOST = 0
MIRROR = 0
NO_SLIP = 0
PARTICLE_WALLS = 0
VISCOSITY_ALONG_R = 0
