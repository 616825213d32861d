"""Sweep case ids follow what the code computes, not its comments or docstrings."""

import importlib.util

import pytest

from sph_core.study import fingerprint

SOURCE = '''
"""A module."""
SCALE = 2.0


def f(x):
    """Double x."""
    return SCALE * x  # times the scale
'''


def _module(tmp_path, text, folder, module="m"):
    (tmp_path / folder).mkdir(exist_ok=True)
    path = tmp_path / folder / f"{module.rsplit('.', 1)[-1]}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(module, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _fingerprint(tmp_path, text, folder, module="m"):
    return fingerprint.modules_fingerprint([_module(tmp_path, text, folder, module)])


def test_comments_docstrings_and_layout_do_not_change_the_fingerprint(tmp_path):
    base = _fingerprint(tmp_path, SOURCE, "a")
    edited = (
        SOURCE.replace("Double x.", "Twice x, see the notes.")
        .replace("# times the scale", "# scaled")
        .replace('"""A module."""', '"""A module.\n\nMore."""')
    )
    assert _fingerprint(tmp_path, "\n\n" + edited, "b") == base


def test_a_changed_formula_or_constant_changes_the_fingerprint(tmp_path):
    base = _fingerprint(tmp_path, SOURCE, "c")
    assert _fingerprint(tmp_path, SOURCE.replace("SCALE = 2.0", "SCALE = 2.5"), "d") != base
    assert _fingerprint(tmp_path, SOURCE.replace("SCALE * x", "SCALE + x"), "e") != base


def test_the_code_version_is_the_same_in_every_process():
    # a set's order follows the string hash seed, and a repr may carry an object's id:
    # neither may reach the fingerprint, or no process would find another's records
    import os
    import subprocess
    import sys

    code = "from sph_core.study import sweep; print(sweep.code_version())"
    seen = {
        subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, "PYTHONHASHSEED": str(seed)},
        ).stdout
        for seed in (1, 2)
    }
    assert len(seen) == 1, seen


@pytest.mark.slow
def test_running_the_drivers_does_not_change_the_code_version():
    # a process that has stepped a driver (Taichi initialised, kernels compiled) must key
    # its records as a fresh process does: a sweep client checks its workers against it
    import subprocess
    import sys

    code = """
from sph_core.study import sweep
from sph_core.sim.drivers import make_driver
from sph_core.sim.scenes import thesis_cube
before = sweep.code_version()
for name, opts in (("numba-serial", {}), ("taichi", {"arch": "cpu"})):
    make_driver(name, thesis_cube(100), **opts).step(1)
sweep.code_version.cache_clear()
print(before, sweep.code_version())
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    before, after = out.stdout.split()
    assert before == after


RENAMES = """
SCALE = 2.0


def f(x):
    def inner(y):
        return SCALE * y
    total = inner(x)
    return total + 1.0
"""


def test_a_module_move_and_local_renames_keep_the_fingerprint(tmp_path):
    # sweep records are keyed by the code version: moving a module into a package or
    # renaming a local variable (or a nested function) computes the same, so it must
    # keep every stored record
    base = _fingerprint(tmp_path, RENAMES, "a", "m")
    assert _fingerprint(tmp_path, RENAMES, "b", "sph_core.sim.m") == base
    renamed = (
        RENAMES.replace("total", "s").replace("inner", "scaled").replace("(y)", "(value)").replace("* y", "* value")
    )
    assert renamed != RENAMES
    assert _fingerprint(tmp_path, renamed, "c") == base


def test_a_function_moved_to_another_module_keeps_the_fingerprint(tmp_path):
    one = _module(tmp_path, "K = 3\n\ndef g(x):\n    return K * x\n\ndef f(x):\n    return g(x) + 1\n", "a", "one")
    split_a = _module(tmp_path, "K = 3\n\ndef g(x):\n    return K * x\n", "b", "lib")
    split_b = _module(tmp_path, "def f(x):\n    return g(x) + 1\n", "b", "user")
    split_b.g = split_a.g  # "from lib import g": fingerprinted in lib only
    assert fingerprint.modules_fingerprint([one]) == fingerprint.modules_fingerprint([split_b, split_a])


def test_an_import_inside_a_function_from_a_moved_module_keeps_the_fingerprint(tmp_path):
    def body(import_line):
        return f"def f(x):\n    {import_line}\n    return sqrt(x) + 1\n"

    # the module is "m" (its package): where in m a helper lives is not what f computes
    base = _fingerprint(tmp_path, body("from m.sim.formulas import sqrt"), "a")
    assert _fingerprint(tmp_path, body("from m.formulas import sqrt"), "b") == base
    assert _fingerprint(tmp_path, body("from . import sqrt"), "c") == base
    assert _fingerprint(tmp_path, body("from m.sim.formulas import exp as sqrt"), "d") != base
    # another library's module is part of what the code computes
    lib = _fingerprint(tmp_path, body("from math import sqrt"), "e")
    assert _fingerprint(tmp_path, body("from cmath import sqrt"), "f") != lib


def test_a_call_to_another_function_or_a_changed_constant_changes_the_fingerprint(tmp_path):
    base = _fingerprint(tmp_path, RENAMES, "a")
    assert _fingerprint(tmp_path, RENAMES.replace("SCALE = 2.0", "SCALE = 2.000001"), "b") != base
    assert _fingerprint(tmp_path, RENAMES.replace("return SCALE * y", "return abs(y)"), "c") != base
    assert _fingerprint(tmp_path, RENAMES.replace("+ 1.0", "- 1.0"), "d") != base


DECORATED = """
import functools

from numba import njit
from numba.extending import intrinsic


@functools.cache
def build(n):
    return n * 2


@intrinsic
def _twice(typingctx, x):
    sig = x(x)

    def codegen(context, builder, signature, args):
        return builder.add(args[0], args[0])

    return sig, codegen


@njit
def kernel(x):
    return x + 1
"""


@pytest.mark.parametrize(
    "edit",
    [
        ("return n * 2", "return n * 3"),  # inside functools.cache
        ("builder.add(args[0], args[0])", "builder.mul(args[0], args[0])"),  # an intrinsic's codegen
        ("return x + 1", "return x - 1"),  # a Numba dispatcher
    ],
)
def test_an_edit_inside_a_decorated_function_changes_the_fingerprint(tmp_path, edit):
    # a cached builder, a Numba intrinsic or dispatcher is hashed by the Python function
    # it wraps, not by its wrapper's type alone
    base = _fingerprint(tmp_path, DECORATED, "a")
    assert _fingerprint(tmp_path, DECORATED.replace("return n * 2", "return n * 2  # doubled"), "b") == base
    assert _fingerprint(tmp_path, DECORATED.replace(*edit), "c") != base
