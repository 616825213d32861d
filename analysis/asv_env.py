"""asv plugin (``"plugins"`` in asv.conf.json): the environment type ``existing-venv``.

asv's own ``existing:PYTHON`` environment names itself, and so its result files, after the
interpreter's absolute path (``<hash>-existing-py_work_main_.venv_bin_python.json``): the same
run from another checkout writes a differently named file.  ``existing-venv:PYTHON`` is that
environment (the interpreter as it is, nothing built or installed) with the path taken
relative to the checkout, the folder asv runs from: ``existing-venv:.venv/bin/python`` is
named ``existing-py_.venv_bin_python`` wherever the checkout lies.  An interpreter outside the
checkout keeps its absolute path, as asv names it.  ``make bench-peers`` runs in it.
"""

from __future__ import annotations

import os

from asv.environment import ExistingEnvironment, get_env_name


def checkout_relative(executable: str, root: str | None = None) -> str:
    """``executable`` relative to ``root`` (default: the current folder, where asv runs)
    where it lies inside it, else as given."""
    root = os.path.abspath(root or os.getcwd())
    path = os.path.abspath(executable)
    if os.path.commonpath([root, path]) != root:
        return path
    return os.path.relpath(path, root)


class CheckoutExistingEnvironment(ExistingEnvironment):
    """asv's ``existing`` environment, named and recorded by the checkout-relative path."""

    tool_name = "existing-venv"

    def __init__(self, conf, executable, requirements, tagged_env_vars):
        super().__init__(conf, executable, requirements, tagged_env_vars)
        # the results' "python" and their machine parameter of that name
        self._python = checkout_relative(self._executable)

    @property
    def name(self):
        # tool "existing", as asv's own: the results stay one series with the older ones
        return get_env_name("existing", self._python.replace(os.path.sep, "_"), {}, self._tagged_env_vars)
