"""``make compare`` and ``make continuous``: asv's regression checks, set up for this suite.

``python -m analysis.regress compare A B [--machine M] [--factor F] [--bench REGEX]``
    asv's comparison table (``asv compare --split``, asv's own printer) of two revisions'
    committed results, of the benchmarks whose name matches ``--bench`` (default: the
    ms-per-step measurements, not the load, accuracy and count tracks beside them).  The
    machine is ``--machine`` where given; else the only machine with results of both
    revisions, or this host where several have them.  Exit 0, or 2 with one line on a bad
    revision, factor, pattern or machine.
``python -m analysis.regress continuous-config DIR``
    writes ``DIR/asv.conf.json``: the project's asv configuration with its results in DIR,
    so that ``asv continuous`` (``make continuous``, the quick protocol) never mixes its
    short runs into the committed full-protocol results of ``.asv/results``.
"""

from __future__ import annotations

import argparse
import json
import re
import socket
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / ".asv" / "results"
# the time per step of every benchmark that times one (Protocol, BestConfig, Threads,
# SphericTest2, Floor's step and floor, Peers)
DEFAULT_BENCH = r"\.(track_step_time|track_step_ms|track_floor_ms|track_ms_per_step)$"
DEFAULT_FACTOR = 1.2


class RegressError(Exception):
    """A one-line error: exit 2."""


def resolve(rev: str) -> str:
    """The full hash of a revision of this repository."""
    if not rev or rev.startswith("-"):
        raise RegressError(f"{rev!r} is not a revision (make compare A=<rev> B=<rev>)")
    done = subprocess.run(
        ["git", "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise RegressError(f"{rev!r} is not a revision of this repository")
    return done.stdout.strip()


def machines_with(commit: str, results: Path = RESULTS) -> set[str]:
    """The machines with a results file of ``commit``."""
    out = set()
    for path in results.glob(f"*/{commit[:8]}-*.json"):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if data.get("commit_hash") == commit:
            out.add(path.parent.name)
    return out


def pick_machine(a: str, b: str, machine: str | None, results: Path = RESULTS, host: str | None = None) -> str:
    both = machines_with(a, results) & machines_with(b, results)
    if machine:
        if machine not in both:
            have = ", ".join(sorted(both)) or "none"
            raise RegressError(
                f"machine {machine!r} has no results of both {a[:8]} and {b[:8]} (machines that do: {have})"
            )
        return machine
    if not both:
        raise RegressError(f"no machine has results of both {a[:8]} and {b[:8]} in {results}")
    if len(both) == 1:
        return next(iter(both))
    host = host or socket.gethostname()
    if host in both:
        return host
    raise RegressError(
        f"several machines have results of both: {', '.join(sorted(both))}: pick one with MACHINE=<name>"
    )


def compare(a: str, b: str, machine: str | None, factor: float, bench: str) -> None:
    """Print asv's table for revisions ``a`` (before) and ``b`` (after)."""
    if not factor > 1:
        raise RegressError(f"factor {factor!r}: must be a number above 1 (1.2: 20 % slower or faster)")
    try:
        pattern = re.compile(bench)
    except re.error as exc:
        raise RegressError(f"bench {bench!r}: not a regular expression ({exc})") from exc
    a, b = resolve(a), resolve(b)
    machine = pick_machine(a, b, machine)

    from asv import config
    from asv.commands.compare import Compare
    from asv.repo import get_repo
    from asv.results import iter_results_for_machine_and_hash

    conf = config.Config.load(str(ROOT / "asv.conf.json"))
    conf.results_dir = str(RESULTS)

    def rows(commit):
        for result in iter_results_for_machine_and_hash(conf.results_dir, machine, commit):
            for key in result.get_all_result_keys():
                if not pattern.search(key):
                    continue
                params = result.get_result_params(key)
                yield (
                    key,
                    params,
                    result.get_result_value(key, params),
                    result.get_result_stats(key, params),
                    result.get_result_samples(key, params),
                    result.benchmark_version.get(key),
                    result.params["machine"],
                    result.env_name,
                )

    repo = get_repo(conf)
    print(f"compare: {a[:8]} -> {b[:8]} on machine {machine}, factor {factor:g}, benchmarks matching {bench}")
    Compare.print_table(
        conf,
        a,
        b,
        factor=factor,
        split=True,
        resultset_1=rows(a),
        resultset_2=rows(b),
        machine=machine,
        sort="ratio",
        commit_names={a: repo.get_name_from_hash(a), b: repo.get_name_from_hash(b)},
    )


def continuous_config(folder: Path) -> Path:
    """``folder/asv.conf.json``: the project's configuration, its results in ``folder``."""
    from asv import util

    conf = util.load_json(str(ROOT / "asv.conf.json"), js_comments=True)
    folder = Path(folder).resolve()
    conf.update(
        repo=str(ROOT),
        benchmark_dir=str(ROOT / conf["benchmark_dir"]),
        env_dir=str(ROOT / conf["env_dir"]),  # the virtualenvs are shared with make bench
        results_dir=str(folder),
        html_dir=str(folder / "html"),
    )
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / "asv.conf.json"
    out.write_text(json.dumps(conf, indent=2) + "\n")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.regress", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compare", help="asv compare of two revisions' committed results")
    c.add_argument("a", help="the revision before")
    c.add_argument("b", help="the revision after")
    c.add_argument("--machine", default=None)
    c.add_argument("--factor", default=str(DEFAULT_FACTOR))
    c.add_argument("--bench", default=DEFAULT_BENCH, help="regular expression of benchmark names")
    k = sub.add_parser("continuous-config", help="the asv configuration make continuous runs with")
    k.add_argument("folder", type=Path)
    args = ap.parse_args(argv)
    try:
        if args.cmd == "compare":
            try:
                factor = float(args.factor)
            except ValueError:
                raise RegressError(f"factor {args.factor!r}: not a number") from None
            compare(args.a, args.b, args.machine or None, factor, args.bench or DEFAULT_BENCH)
        else:
            print(continuous_config(args.folder))
    except RegressError as exc:
        print(f"{args.cmd}: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
