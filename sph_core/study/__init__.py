"""Accuracy and stability: the validation metrics, the resumable sweeps (and their Dask
engine), the model ladder and the code fingerprint that names a record's code.  Built on
:mod:`sph_core.sim` and :mod:`sph_core.machine`."""
