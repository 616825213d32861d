"""make compare and make continuous (analysis/regress.py): asv's regression checks.

compare runs on the committed results (no benchmark runs); continuous is checked only as far
as the configuration it runs with: running it times two commits, which no test does.
"""

import re
from pathlib import Path

import pytest

from analysis import regress

ROOT = Path(__file__).resolve().parent.parent
# two committed full-protocol runs of one machine: the search in vector IR, then the Verlet
# list built cell by cell (docs/protocol.md's example)
BEFORE, AFTER = "d6457fa3", "b0b4f2c8"


def test_compare_prints_asvs_table_of_the_time_per_step_benchmarks(capsys):
    regress.compare(BEFORE, AFTER, None, 1.2, regress.DEFAULT_BENCH)
    out = capsys.readouterr().out
    assert out.startswith(f"compare: {BEFORE} -> {AFTER} on machine vm-amd-epyc, factor 1.2")
    assert "Benchmarks that have improved:" in out
    rows = re.findall(r"^\|[^|]*\|[^|]*\|[^|]*\|[^|]*\| (bench_\S+?)\(", out, re.M)
    assert "bench_protocol.Protocol.track_step_time" in rows and "bench_peers.Peers.track_ms_per_step" in rows
    assert all(re.search(regress.DEFAULT_BENCH, name) for name in rows)
    # numba-parallel at 75,000 particles: 44.3 ms -> 33.4 ms, improved beyond 1.2
    line = next(x for x in out.splitlines() if "Protocol.track_step_time('numba-parallel', 75000)" in x)
    assert line.startswith("| -") and "0.75" in line


@pytest.mark.parametrize(
    "a, b, machine, factor, bench, message",
    [
        (BEFORE, "no-such-rev", None, 1.2, ".", "'no-such-rev' is not a revision"),
        (BEFORE, "--all", None, 1.2, ".", "is not a revision"),
        (BEFORE, AFTER, "vm", 1.2, ".", "machine 'vm' has no results of both"),
        (BEFORE, AFTER, None, 1.0, ".", "must be a number above 1"),
        (BEFORE, AFTER, None, 1.2, "(", "not a regular expression"),
        ("31045843", BEFORE, None, 1.2, ".", "no machine has results of both"),
    ],
)
def test_compare_refuses_bad_input_in_one_line(a, b, machine, factor, bench, message):
    with pytest.raises(regress.RegressError, match=re.escape(message)):
        regress.compare(a, b, machine, factor, bench)


def test_the_machine_is_the_one_with_both_or_this_host(tmp_path):
    for machine in ("m1", "m2"):
        for commit in ("a" * 40, "b" * 40):
            (tmp_path / machine).mkdir(exist_ok=True)
            (tmp_path / machine / f"{commit[:8]}-env.json").write_text(f'{{"commit_hash": "{commit}"}}')
    with pytest.raises(regress.RegressError, match="several machines have results of both: m1, m2"):
        regress.pick_machine("a" * 40, "b" * 40, None, tmp_path, host="elsewhere")
    assert regress.pick_machine("a" * 40, "b" * 40, None, tmp_path, host="m2") == "m2"
    (tmp_path / "m1" / f"{'b' * 8}-env.json").unlink()
    assert regress.pick_machine("a" * 40, "b" * 40, None, tmp_path, host="elsewhere") == "m2"


def test_the_makefile_compares_what_the_module_does():
    make = (ROOT / "Makefile").read_text()
    bench = re.search(r"^BENCH\s*\?=\s*(.*)$", make, re.M).group(1).replace("$$", "$")
    factor = re.search(r"^FACTOR\s*\?=\s*(.*)$", make, re.M).group(1)
    assert bench == regress.DEFAULT_BENCH and float(factor) == regress.DEFAULT_FACTOR


def test_continuous_runs_with_its_own_results_folder(tmp_path):
    from asv import config

    path = regress.continuous_config(tmp_path / "continuous")
    conf = config.Config.load(str(path))
    assert Path(conf.results_dir) == tmp_path / "continuous"
    assert Path(conf.repo) == ROOT and conf.branches == ["main"] and conf.plugins == [".analysis.asv_env"]
    assert Path(conf.env_dir) == ROOT / ".asv" / "env"
