"""The Numba drivers' compile machinery: which functions :func:`build` compiles, with
which Numba options, and the on-disk cache it compiles them into.

The kernels, plain functions in :mod:`sph_core.sim.drivers.numba_walk` and
:mod:`sph_core.sim.drivers.numba_lists`, mark themselves for :func:`build` with
:func:`_compiled`, :func:`_both` or ``inline``, which register them in ``_SOURCES``;
:func:`build` compiles them per model, for the drivers of
:mod:`sph_core.sim.drivers.numba_cpu`, in one namespace made of the globals of every
module that holds kernels.
"""

from __future__ import annotations

import functools
import os
import types

import numba
from numba import njit

from sph_core.sim import grid as _grid
from sph_core.sim import model as _model
from sph_core.sim import physics as _phys
from sph_core.sim.model import Model


def _cache_dir() -> str:
    """The root of this code's Numba cache: one folder per version of the sources the
    kernels are built from, with one subfolder per model (:func:`build`).

    Numba keys a cached function on its own source file only: a kernel that inlined a
    formula of physics.py (or a helper of another kernel module) would be reused
    unchanged after that file changed.  The folder name is a hash of every module the
    compiled code comes from (this one, the kernels' modules, physics, grid, the model
    registry), so any change there compiles afresh.  Under $NUMBA_CACHE_DIR if set, else
    ~/.cache/sphbench (the temp folder where that is not writable).
    """
    import hashlib
    import tempfile

    from sph_core.sim import model as _model_pkg
    from sph_core.sim.drivers import numba_lists, numba_walk

    h = hashlib.sha1()
    folder = os.path.dirname(_model_pkg.__file__)
    paths = [_phys.__file__, _grid.__file__, __file__, numba_walk.__file__, numba_lists.__file__] + sorted(
        os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".py")
    )
    for path in paths:
        with open(path, "rb") as f:
            h.update(f.read())
    h.update(numba.__version__.encode())
    name = "numba-" + h.hexdigest()[:16]
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "sphbench"
    )
    for folder in (os.path.join(base, name), os.path.join(tempfile.gettempdir(), "sphbench-" + name)):
        try:  # a read-only home must not stop the drivers: fall back to the temp folder
            os.makedirs(folder, exist_ok=True)
            if os.access(folder, os.W_OK):
                return folder
        except OSError:
            pass
    return os.path.join(base, name)


# error_model="numpy": no zero-division checks in the hot loops (a zero density
# would give inf/NaN, which the divergence guard reports, instead of raising)
_opts = dict(cache=True, nogil=True, error_model="numpy")
# the optimised driver lets LLVM assume finite values, contract to FMA and use
# reciprocals and fast math functions; the serial one keeps strict IEEE order as the
# faithful baseline.  Not "reassoc" (fastmath=True): Numba optimises a parallel kernel
# loaded from its cache otherwise than one it has just compiled, and with reassociation
# the two summed nearly cancelling terms (Fourtakas's diffusion at rest) in different
# orders, so a run's last bits, and then a chaotic flow, depended on the cache's state.
_fast = dict(_opts, fastmath={"nnan", "ninf", "nsz", "arcp", "contract", "afn"})
# Formulas and helpers are inlined into each kernel at Numba's IR level, so the kernel's
# own flags apply to them and the machine code does not depend on whether a callee
# was compiled in this process or loaded from the cache: without this, cold and warm
# caches gave trajectories that differ in the last bit and then chaotically.
_inline = dict(_opts, inline="always")

# Every function of this module that build() compiles, with its Numba options
_SOURCES: dict = {}
_SERIAL = _opts  # numba-serial: one thread, strict IEEE order
_PARALLEL = dict(parallel=True, **_fast)  # numba-parallel: prange on all cores, fastmath without reassociation


def _compiled(**options):
    """Mark a function for :func:`build` (compiled per model with ``options``)."""

    def mark(f):
        _SOURCES[f.__name__] = (f, options)
        return f

    return mark


def _both(f):
    """Mark a function (a loop over ``prange``) for :func:`build` twice, as the two drivers'
    ``serial_<name>`` (without ``parallel``, where ``prange`` is ``range``) and
    ``parallel_<name>``: one source for both."""
    _SOURCES["serial_" + f.__name__] = (f, _SERIAL)
    _SOURCES["parallel_" + f.__name__] = (f, _PARALLEL)
    return f


inline = _compiled(**_inline)


# ============================================================================
# One compiled set of kernels per model
# ============================================================================
_GRID = {f.__name__: f for f in (_grid.cell_coordinate, _grid.cell_id, _grid.prime_key, _grid.linear_key)}


@functools.cache
def build(model: Model) -> types.SimpleNamespace:
    """The kernels of :mod:`~sph_core.sim.drivers.numba_walk` and
    :mod:`~sph_core.sim.drivers.numba_lists` compiled for ``model``: its formulas bound
    in, its flags as compile-time constants, cached on disk in a folder of the model's own
    (``<cache>/<model key hash>``), since Numba keys its cache on the source only."""
    import hashlib

    # the modules of the kernels, which register them in _SOURCES as they are imported
    from sph_core.sim.drivers import numba_lists, numba_walk

    digest = hashlib.sha1(model.key.encode()).hexdigest()[:12]
    folder = os.path.join(_cache_dir(), digest)
    options = {name: opts for name, (_f, opts) in _SOURCES.items()}

    def wrap(name, f):
        # A qualified name of its own for every compiled function of every model.  Numba
        # names a function's cache files after it (the variants of one source,
        # serial_integrate and parallel_integrate, get one entry each: files
        # numba_walk.<name>-<model>-<line>.*), and its runtime environment (the constants a
        # compiled function reads, e.g. the dtype of the array it returns) after it and a
        # counter of the compiling process: two models' copies under one name, compiled by
        # two processes and loaded by a third, shared one environment
        # ("NRT_adapt_ndarray_to_python: 'descr' is NULL").
        f.__qualname__ = f"{name}-{digest}"
        return njit(**options.get(name, _inline))(f)

    # The other names the kernels read (np, prange, the intrinsics, the walks' constants,
    # the flags' placeholders): the globals of every module that holds kernels, merged as
    # when they were one module, so a name two of them bind must be one object (their own
    # __name__, __file__, ... apart: this module's are kept)
    merged = dict(globals())
    for module in (numba_walk, numba_lists):
        for name, value in vars(module).items():
            if not name.startswith("__") and merged.setdefault(name, value) is not value:
                raise RuntimeError(f"{name!r} is bound to two objects in the modules of the Numba kernels")
    base = {**vars(_grid), **vars(_phys), **merged}
    functions = {**_GRID, **_phys.COMPILED, **{n: f for n, (f, _o) in _SOURCES.items()}}
    saved = numba.config.CACHE_DIR
    # Numba picks a function's cache folder when it is decorated
    numba.config.CACHE_DIR = folder
    try:
        ns = _model.namespace(model, functions, wrap, base)
    finally:
        numba.config.CACHE_DIR = saved
    _rebuild_unreadable_cache(ns)
    return types.SimpleNamespace(**{n: ns[n] for n in _SOURCES}, cache_dir=folder)


def _rebuild_unreadable_cache(namespace: dict) -> None:
    """A cache entry that cannot be read (truncated, garbage) is rebuilt, not fatal.

    Wraps the cache of every compiled function in ``namespace`` (one model's, :func:`build`): a failed load prints
    one warning line (once per cache folder), resets that function's entry
    (``Cache.flush``) and loads once more, which now misses, so Numba compiles the
    function afresh and saves a good entry.
    """
    import sys

    from numba.core.dispatcher import Dispatcher

    warned = set()

    def guard(cache):
        load = cache.load_overload

        def load_overload(sig, target_context):
            try:
                return load(sig, target_context)
            except Exception as exc:  # noqa: BLE001 - any unreadable entry
                folder = cache._cache_path
                if folder not in warned:
                    warned.add(folder)
                    print(
                        f"sphbench: warning: unreadable Numba cache in {folder} "
                        f"({type(exc).__name__}: {' '.join(str(exc).split())}); rebuilding it",
                        file=sys.stderr,
                    )
                cache.flush()  # Numba's own reset of this function's entry
                return load(sig, target_context)

        cache.load_overload = load_overload

    for obj in list(namespace.values()):
        cache = getattr(obj, "_cache", None)
        if isinstance(obj, Dispatcher) and hasattr(cache, "_cache_path"):
            guard(cache)
