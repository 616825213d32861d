"""Sweep case ids follow what the code computes, not its comments or docstrings."""
import importlib.util

from sph_core import fingerprint

SOURCE = '''
"""A module."""
SCALE = 2.0


def f(x):
    """Double x."""
    return SCALE * x  # times the scale
'''


def _fingerprint(tmp_path, text, name):
    (tmp_path / name).mkdir()
    path = tmp_path / name / "m.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("m", path)  # one module name for all
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return fingerprint.modules_fingerprint([mod])


def test_comments_docstrings_and_layout_do_not_change_the_fingerprint(tmp_path):
    base = _fingerprint(tmp_path, SOURCE, "a")
    edited = SOURCE.replace("Double x.", "Twice x, see the notes.").replace(
        "# times the scale", "# scaled").replace('"""A module."""', '"""A module.\n\nMore."""')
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

    code = "from sph_core import sweep; print(sweep.code_version())"
    seen = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": str(seed)}).stdout for seed in (1, 2)}
    assert len(seen) == 1, seen


def test_running_the_drivers_does_not_change_the_code_version():
    # a process that has stepped a driver (Taichi initialised, kernels compiled) must key
    # its records as a fresh process does: a sweep client checks its workers against it
    import subprocess
    import sys

    code = """
from sph_core import sweep
from sph_core.drivers import make_driver
from sph_core.scenes import thesis_cube
before = sweep.code_version()
for name, opts in (("numba-serial", {}), ("taichi", {"arch": "cpu"})):
    make_driver(name, thesis_cube(100), **opts).step(1)
sweep.code_version.cache_clear()
print(before, sweep.code_version())
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    before, after = out.stdout.split()
    assert before == after
