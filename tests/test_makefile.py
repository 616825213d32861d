"""The Makefile passes what comes from the command line to its commands as data: a
MACHINE, PYTHON or SWEEP_ARGS holding shell syntax reaches the program as one argument
(or, for SWEEP_ARGS, words), and never runs.  Each target runs for real in a copy of the
Makefile whose virtualenv is a set of stand-ins that log their arguments."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HOSTILE = ["a;touch INJECTED", "$(touch INJECTED)", "`touch INJECTED`", "a'b;touch INJECTED", "my machine", "-h"]
STANDIN = '#!/bin/sh\nfor a in "$@"; do printf "%s\\n" "$a"; done > "$(dirname "$0")/../../argv-$(basename "$0")"\n'


@pytest.fixture
def checkout(tmp_path):
    """A copy of the Makefile and pyproject.toml, its .venv up to date (the stamp) and made
    of stand-ins: ``.venv/bin/python`` and ``asv`` write their arguments, one a line, to
    ``argv-python`` / ``argv-asv``."""
    if shutil.which("make") is None:
        pytest.skip("no make here")
    for name in ("Makefile", "pyproject.toml"):
        shutil.copy(ROOT / name, tmp_path / name)
    bin_ = tmp_path / ".venv" / "bin"
    bin_.mkdir(parents=True)
    for tool in ("python", "asv"):
        (bin_ / tool).write_text(STANDIN)
        (bin_ / tool).chmod(0o755)
    cksum = subprocess.run(
        "cat pyproject.toml | cksum | cut -d' ' -f1", shell=True, cwd=tmp_path, capture_output=True, text=True
    ).stdout.strip()
    (tmp_path / ".venv" / f".installed-{cksum}").touch()
    return tmp_path


def make(checkout, *args):
    env = {k: v for k, v in os.environ.items() if k not in ("MACHINE", "SWEEP_ARGS", "MAKEFLAGS")}
    return subprocess.run(["make", "-s", *args], cwd=checkout, capture_output=True, text=True, env=env, timeout=60)


def argv(checkout, tool):
    return (checkout / f"argv-{tool}").read_text().splitlines()


@pytest.mark.parametrize("target", ["bench-machine", "bench", "bench-quick", "bench-spheric"])
@pytest.mark.parametrize("name", HOSTILE)
def test_a_machine_name_reaches_its_commands_as_one_argument_and_never_runs(checkout, target, name):
    proc = make(checkout, target, f"MACHINE={name}")
    assert not (checkout / "INJECTED").exists(), proc.stderr
    assert proc.returncode == 0, proc.stderr
    assert argv(checkout, "python")[-1] == name  # python -m benchmarks.common NAME
    if target != "bench-machine":
        asv = argv(checkout, "asv")
        assert asv[asv.index("--machine") + 1] == name


@pytest.mark.parametrize("target", ["sweep", "sweep-quick", "sweep-large"])
def test_sweep_args_are_words_never_shell(checkout, target):
    proc = make(checkout, target, "SWEEP_ARGS=--serial;touch INJECTED $(touch INJECTED) * `touch INJECTED`")
    assert not (checkout / "INJECTED").exists(), proc.stderr
    assert proc.returncode == 0, proc.stderr
    words = ["--serial;touch", "INJECTED", "$(touch", "INJECTED)", "*", "`touch", "INJECTED`"]
    assert argv(checkout, "python")[-len(words) :] == words


def test_the_makefiles_own_variables_cannot_be_set_from_the_command_line(checkout):
    proc = make(checkout, "bench-machine", "BIN=;touch INJECTED;", "ASVRUN=touch INJECTED;", "MACHINE=vm")
    assert not (checkout / "INJECTED").exists(), proc.stderr
    assert proc.returncode == 0 and argv(checkout, "python")[-1] == "vm", proc.stderr


@pytest.mark.parametrize("value", HOSTILE)
def test_compare_continuous_and_preview_take_their_values_as_data(checkout, value):
    proc = make(checkout, "compare", *(f"{v}={value}" for v in ("A", "B", "FACTOR", "BENCH", "MACHINE")))
    assert not (checkout / "INJECTED").exists() and proc.returncode == 0, proc.stderr
    assert argv(checkout, "python")[3:] == [value, value, "--factor", value, "--bench", value, "--machine", value]
    proc = make(checkout, "preview", f"PORT={value}")
    assert not (checkout / "INJECTED").exists() and proc.returncode == 0, proc.stderr
    assert argv(checkout, "python")[-1] == value
    proc = make(checkout, "continuous", f"MACHINE={value}", f"FACTOR={value}")
    assert not (checkout / "INJECTED").exists() and proc.returncode == 0, proc.stderr
    asv = argv(checkout, "asv")
    assert asv[asv.index("--machine") + 1] == value and asv[asv.index("--factor") + 1] == value


def test_a_default_with_a_dollar_reaches_the_command_as_make_means_it(checkout):
    proc = make(checkout, "compare", "A=1", "B=2")
    assert proc.returncode == 0, proc.stderr
    python = argv(checkout, "python")
    assert python[python.index("--bench") + 1].endswith("track_ms_per_step)$")  # one $, as `$$` means in make
    assert "--machine" not in python  # MACHINE's default: not passed
