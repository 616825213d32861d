"""The machine: its hardware record, the compute devices Taichi can reach, and the load
on it around a measurement.  The lowest layer: imports nothing else of sph_core."""
