"""Speed: the thesis protocol (one timed run of a driver on a scene) and the price of
each model rung.  Built on :mod:`sph_core.sim` and :mod:`sph_core.machine`."""
