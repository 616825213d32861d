"""The simulation: the Scene and its presets, the model registry, the physics, the grid,
the brute-force reference and the drivers, and the diagnostics of a run.  Imports only
the machine layer."""
