"""One loader: every asv results file under a results folder into one tidy frame.

Rows are (machine, commit, env, driver, n) protocol runs with the per-step
samples, their statistics, the stage timings, the accuracy tracks, and what the
protocol record next to the results says (arch really used, precision, hash,
settings, divergence).  Files that are corrupt, from another asv results
version, or shortened are reported by name in ``problems``; shortened runs are
kept but flagged (``full_protocol`` False) so the full-protocol tables leave
them out.  Nothing is ever deleted.
"""

from __future__ import annotations

import ast
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from sph_core.bench.protocol import DEFAULT_STEPS, DEFAULT_WARMUP
from sph_core.machine import loadcheck

ASV_RESULTS_VERSION = 2
PREFIX = "bench_protocol.Protocol."
# the same protocol in each driver's best configuration (sph_core.bench.protocol.BEST_CONFIG):
# its rows are labelled "<driver> (<hash> hash)"
BEST_PREFIX = "bench_protocol.BestConfig."
# numba-parallel in its best configuration on 1, 2, ... threads (params: threads, n): its
# rows go into Loaded.threads, never into the frame the protocol tables read
THREADS_PREFIX = "bench_protocol.Threads."
# the Floor benchmark: its tracks -> the columns of Loaded.floor
FLOOR_PREFIX = "bench_protocol.Floor."
FLOOR_TRACKS = {
    "track_floor_ms": "floor_ms",
    "track_step_ms": "step_ms",  # only where step and floor were timed alternately
    "track_pair_interactions_per_s": "pairs_per_s",
    "track_step_over_floor": "step_over_floor",
}
PROTOCOL_CLASSES = ((PREFIX, "thesis"), (BEST_PREFIX, "best"))  # (prefix, config): the frame's rows
PEERS_PREFIX = "bench_peers.Peers."
# the peers' timed SPHERIC Test 2 (benchmarks.common.peer_spheric_run): its results and the
# config of its peers' records
PEERS_T2_PREFIX = "bench_peers.PeersSphericTest2."
PEERS_T2_CONFIG = "peers-spheric-test2"
# the suite's benchmarks with sections of their own (a results file of only these, e.g. from
# `make bench-peers` or `make bench-spheric`, is not a broken protocol file)
OTHER_PREFIXES = (PEERS_PREFIX, PEERS_T2_PREFIX, "bench_protocol.SphericTest2.")
RECORD_DIR = "sphbench-records"


@dataclass
class Loaded:
    frame: pd.DataFrame
    machines: dict = field(default_factory=dict)  # machine name -> machine.json (+ record hardware)
    problems: list = field(default_factory=list)  # "path: what is wrong"
    threads: pd.DataFrame = field(default_factory=pd.DataFrame)  # the Threads benchmark's rows
    floor: pd.DataFrame = field(default_factory=pd.DataFrame)  # the Floor benchmark's (floor_rows)


def _combos(params):
    """asv flattens parameter combinations in itertools.product order."""
    import itertools

    values = [[ast.literal_eval(v) for v in p] for p in params]
    return list(itertools.product(*values))


def _records(machine_dir: Path, problems: list) -> dict:
    """Protocol records by (commit[:8], driver or peer code, n, config) -> {env_name: record};
    config: "thesis", "best", "peers" or "threads-<k>" (the Threads benchmark at k threads)."""
    out: dict = {}
    for path in sorted((machine_dir / RECORD_DIR).glob("*.record")):
        try:
            rec = json.loads(path.read_text())
            if not isinstance(rec, dict):
                raise TypeError(f"a JSON {type(rec).__name__}, not an object")
            config = "peers" if "code" in rec else str(rec.get("config", "thesis"))
            if config == "threads":
                config = f"threads-{int(rec['threads_requested'])}"
            if config == "peers" and "dx" in rec:  # a peer's timed Test 2: its fluid particles for N
                config = PEERS_T2_CONFIG
            name = str(rec["code"] if "code" in rec else rec["driver"])
            n = rec["n_fluid"] if config == PEERS_T2_CONFIG else rec["n"]
            key = str(rec.get("commit") or "")[:8], name, int(n), config
            for name in ("driver_info", "hardware"):
                if not isinstance(rec.get(name, {}), dict):
                    raise TypeError(f"{name} is not an object")
        except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError) as exc:
            problems.append(f"{path}: unreadable protocol record ({_why(exc)}); not used")
            continue
        out.setdefault(key, {})[rec.get("env_name")] = rec
    return out


def _why(exc) -> str:
    """An exception in a few words: its type where the message alone says little."""
    text = " ".join(str(exc).split())
    if isinstance(exc, KeyError):
        return f"missing key {text}"
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _bad_samples(samples) -> str | None:
    """Why per-step samples cannot be used (None if they can): NaN, infinite, <= 0."""
    a = samples
    nan, inf, neg = int(np.isnan(a).sum()), int(np.isinf(a).sum()), int((a <= 0).sum())
    parts = [f"{k} {what}" for k, what in ((nan, "NaN"), (inf, "infinite"), (neg, "<= 0")) if k]
    if not parts:
        return None
    return f"{' and '.join(parts)} of {a.size} per-step samples"


def _record_for(records: dict, commit: str, env: str, driver: str, n: int, config: str = "thesis") -> dict:
    """The record of one run: same env where asv told the benchmark its env name
    (it does not in `existing` environments), else the only record of that run."""
    by_env = records.get((commit[:8], driver, int(n), config), {})
    if env in by_env:
        return by_env[env]
    return next(iter(by_env.values())) if len(by_env) == 1 else {}


def _arch(driver: str, info: dict) -> tuple:
    """(arch label, is_gpu) of a run as its record has them.  A Vulkan record from before
    the device probe (no ``device_type``) cannot show it ran on a GPU (lavapipe, Mesa's
    software device, was then recorded as ``taichi/vulkan``, is_gpu true): not a GPU."""
    arch = info.get("arch") or ("cpu" if driver.startswith("numba") else None)
    is_gpu = bool(info.get("is_gpu", False))
    if arch == "taichi/vulkan" and "device_type" not in info:
        return "taichi/vulkan (device not recorded)", False
    return arch, is_gpu


# a results file dated more than this after now is dated wrong (clocks of machines differ by
# seconds to hours, not days): its runs are kept, undated, and never the newest
FUTURE_SLACK = pd.Timedelta(days=1)


def results_date(data, now: pd.Timestamp | None = None) -> tuple:
    """(date, problem) of an asv results file: its ``date`` (ms since the epoch, UTC) as a
    Timestamp and None; NaT and why where it is none (not a number) or lies in the future
    (after ``now``, default the current UTC time, plus :data:`FUTURE_SLACK`), so that no
    wrong date decides which run is the newest; NaT and None where it has no date."""
    raw = data.get("date") if isinstance(data, dict) else None
    if raw is None:
        return pd.NaT, None
    try:
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise TypeError
        date = pd.to_datetime(raw, unit="ms")
    except (TypeError, ValueError, OverflowError, pd.errors.OutOfBoundsDatetime):
        return pd.NaT, f"its date {str(raw)[:40]!r} is not a time in ms since 1970"
    now = pd.Timestamp.now("UTC").tz_localize(None) if now is None else now
    if pd.isna(date) or date > now + FUTURE_SLACK:
        return pd.NaT, f"dated {date:%Y-%m-%d}, in the future"
    return date, None


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not (isinstance(v, float) and math.isnan(v))


def _machine(mdir: Path, result_files: list, problems: list) -> dict | None:
    """The machine record of a machine folder: its machine.json, or, where that is
    missing, the machine parameters asv stores in each results file (named)."""
    machine_json = mdir / "machine.json"
    if machine_json.exists():
        try:
            machine = json.loads(machine_json.read_text())
            if not isinstance(machine, dict):
                raise TypeError(f"a JSON {type(machine).__name__}, not an object")
            return machine
        except (OSError, ValueError, TypeError, UnicodeDecodeError) as exc:
            # as where it is missing: the results stay, with the results files' machine parameters
            if not result_files:
                problems.append(
                    f"{machine_json}: corrupt machine file ({_why(exc)}) and no asv results files; folder ignored"
                )
                return None
            problems.append(
                f"{machine_json}: corrupt machine file ({_why(exc)}); its {len(result_files)} results file(s) are "
                "reported with their own machine parameters under the folder's name (GPU and other extras not recorded)"
            )
            return _params_machine(result_files)
    if not result_files:
        problems.append(f"{mdir}: neither machine.json nor asv results files; folder ignored")
        return None
    problems.append(
        f"{mdir}: no machine.json; its results are reported with the machine "
        "parameters of the results files (GPU and other extras not recorded)"
    )
    return _params_machine(result_files)


def _params_machine(result_files: list) -> dict:
    """The machine parameters asv stores in a machine's first results file ({} if none)."""
    try:
        params = json.loads(result_files[0].read_text()).get("params")
        return {k: v for k, v in params.items() if isinstance(v, (str, int, float))}
    except (OSError, ValueError, AttributeError, UnicodeDecodeError):
        return {}


def _machine_json_ok(mdir: Path) -> bool:
    """Whether ``mdir/machine.json`` is a readable JSON object (whose name then counts)."""
    try:
        return isinstance(json.loads((mdir / "machine.json").read_text()), dict)
    except (OSError, ValueError, UnicodeDecodeError):
        return False


def record_hardware(hw) -> dict:
    """A run's hardware record (:func:`sph_core.machine.hardware.record`) as machine.json keys:
    ``cpu_model``/``cpu``, ``num_cpu``, ``ram`` (bytes), ``gpu``, ``gpu_memory``,
    ``gpu_driver`` (those it records; {} for no record)."""
    if not isinstance(hw, dict) or not hw.get("cpu"):
        return {}
    from sph_core.machine import hardware

    ident = hardware.identity(hw)
    out = {"cpu_model": ident["cpu"], "cpu": ident["cpu"]}
    if ident["cores"] is not None:
        out["num_cpu"] = str(ident["cores"])
    if ident["ram_gib"] is not None:
        out["ram"] = str(round(ident["ram_gib"] * 2**30))
    if isinstance(hw.get("gpus"), list):
        gpus = [g for g in hw["gpus"] if isinstance(g, dict)]
        for key, attr in (("gpu", "name"), ("gpu_memory", "memory"), ("gpu_driver", "driver_version")):
            out[key] = "; ".join(str(g.get(attr, "?")) for g in gpus) or "none"
    return out


def _runs_hardware(mdir: Path, machine: dict, rows: list, records: dict, problems: list) -> dict:
    """The machine record with the hardware its runs recorded (the latest dated run's):
    machine.json is rewritten by every run under its name, so it can describe another
    machine that came later under the same name.  Names in ``problems`` a machine.json
    whose CPU model or core count is not that of the runs, and runs of more than one
    machine under one name."""
    from sph_core.machine import hardware

    seen: dict = {}  # (CPU, cores) -> (identity, commits)
    for (commit, *_), by_env in sorted(records.items()):
        for rec in by_env.values():
            if record_hardware(rec.get("hardware")):
                ident = hardware.identity(rec["hardware"])
                key = (hardware.cpu_key(ident["cpu"]), ident["cores"])
                seen.setdefault(key, (ident, set()))[1].add(commit or "?")
    if not seen:
        return machine

    def runs(ident, commits):
        return f"{hardware.describe(ident)} (commit{'s' if len(commits) > 1 else ''} {', '.join(sorted(commits))})"

    if len(seen) > 1:
        problems.append(
            f"{mdir}: runs of {len(seen)} different machines under one machine name: "
            + "; ".join(runs(*v) for v in seen.values())
            + "; each section names the hardware of its own runs"
        )
    written = (mdir / "machine.json").exists()
    source = f"{mdir / 'machine.json'}" if written else f"{mdir}: the results files' machine parameters"
    stated = hardware.machine_identity(machine)
    for ident, commits in seen.values():
        if hardware.identity_differences(stated, ident, fields=("cpu", "cores")):
            problems.append(
                f"{source}: says {hardware.describe({**stated, 'ram_gib': None, 'gpu': None})}, "
                f"but the runs' own records say {runs(ident, commits)}"
                f"{' (written by another machine of the same name?)' if written else ''}; "
                "the report shows the runs' hardware"
            )
    dated = [r for r in rows if record_hardware(r.get("hardware"))]
    hw = (
        max(dated, key=lambda r: r["date"] if pd.notna(r["date"]) else pd.Timestamp.min)["hardware"]
        if dated
        else next(
            rec["hardware"]
            for by_env in records.values()
            for rec in by_env.values()
            if record_hardware(rec.get("hardware"))
        )
    )
    return {**machine, **record_hardware(hw)}


def load_results(results_dir) -> Loaded:
    results_dir = Path(results_dir)
    rows, threads, floors, machines, problems = [], [], [], {}, []
    seen: dict = {}  # (machine, commit, env) -> the results file that holds that asv run
    if not results_dir.is_dir():
        return Loaded(pd.DataFrame(), machines, [f"{results_dir}: no results folder"])
    for mdir in sorted(p for p in results_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
        result_files = sorted(p for p in mdir.glob("*.json") if p.name != "machine.json")
        machine = _machine(mdir, result_files, problems)
        if machine is None:
            continue
        # asv names the folder after the machine; without machine.json the folder decides
        name = str(machine.get("machine") or mdir.name) if _machine_json_ok(mdir) else mdir.name
        records = _records(mdir, problems)
        floor_records = _floor_records(mdir, problems)
        first_row = len(rows)
        for path in result_files:
            try:
                data = json.loads(path.read_text())
            except (OSError, ValueError, UnicodeDecodeError) as exc:
                problems.append(f"{path}: corrupt results file ({_why(exc)}); skipped")
                continue
            if not isinstance(data, dict) or data.get("version") != ASV_RESULTS_VERSION:
                problems.append(
                    f"{path}: asv results version {data.get('version') if isinstance(data, dict) else '?'}"
                    f", expected {ASV_RESULTS_VERSION}; skipped"
                )
                continue
            run = (name, str(data.get("commit_hash")), str(data.get("env_name")))
            if run in seen:  # a copy, or two folders under one machine name: counted once
                problems.append(
                    f"{path}: the same asv run (machine {name}, commit {run[1][:8]}, env {run[2]}) as "
                    f"{seen[run]}; counted once, from the latter"
                )
                continue
            seen[run] = path
            date, wrong = results_date(data)
            if wrong:
                problems.append(
                    f"{path}: {wrong}: a date no run can have, so its runs are kept undated and never "
                    "taken for the newest"
                )
                data = {**data, "date": None}
            try:
                found = _rows(name, data, records, path, problems)
                threaded = _rows(name, data, records, path, problems, classes=((THREADS_PREFIX, "threads"),))
            except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
                problems.append(f"{path}: unexpected layout ({_why(exc)}); skipped")
                continue
            threads.extend(threaded or [])
            floors.extend(floor_rows(name, data, floor_records))
            ours = any(k.startswith(OTHER_PREFIXES) for k in data.get("results", {}))
            if found is None and threaded is None and not ours:
                problems.append(
                    f"{path}: no {PREFIX}track_step_time in it (results of another benchmark suite?); skipped"
                )
            rows.extend(found or [])
        machines[name] = _runs_hardware(mdir, machine, rows[first_row:], records, problems)
    frame = pd.DataFrame(rows)
    if not frame.empty:
        short = frame[~frame["full_protocol"] & frame["status"].eq("ok")]
        for (m, c), g in short.groupby(["machine", "commit"]):
            problems.append(
                f"{m}/{c[:8]}: shortened protocol (steps {sorted(set(g['steps']))}, "
                f"warmup {sorted(set(g['warmup']))}); kept out of the full-protocol tables"
            )
        # runs without timings (other than drivers that cannot run here): say which and why
        why = {
            "failed": "no timing (the benchmark failed, or the run was interrupted)",
            "diverged": "diverged, so no timing",
        }
        lost = frame[frame["status"].isin(["failed", "diverged"]) | frame["status"].str.startswith("no samples")]
        for (m, c, status), g in lost.groupby(["machine", "commit", "status"]):
            runs = ", ".join(f"{d} N={n}" for d, n in sorted(zip(g["driver"], g["n"])))
            problems.append(f"{m}/{c[:8]}: {runs}: {why.get(status, status)}; left out of the tables")
        # runs taken under load (sph_core.machine.loadcheck.RULE): named with the reason, kept out
        loaded = frame[frame["status"].eq("ok") & frame["load_status"].eq("loaded")]
        for (m, c), g in loaded.groupby(["machine", "commit"]):
            runs = "; ".join(f"{d} N={n} ({w})" for d, n, w in sorted(zip(g["driver"], g["n"], g["load_why"])))
            problems.append(f"{m}/{c[:8]}: taken under load, so kept out of the tables and the summary: {runs}")
    threads = pd.DataFrame(threads)
    _threads_problems(threads, problems)
    floor = pd.DataFrame(
        floors, columns=["machine", "commit", "date", "n", "scene", *FLOOR_TRACKS.values(), *FLOOR_RUN]
    )
    return Loaded(frame, machines, problems, threads, floor)


FLOOR_RUN = ("method", "load_status", "load_why")  # Loaded.floor's columns from the *.floor record


def _floor_records(machine_dir: Path, problems: list) -> dict:
    """The Floor benchmark's own records (``benchmarks.common.floor_run``: ``*-floor-<scene>-<n>.floor``
    beside the protocol records) by (commit[:8], scene, n)."""
    out: dict = {}
    for path in sorted((machine_dir / RECORD_DIR).glob("*.floor")):
        try:
            rec = json.loads(path.read_text())
            scene = str(rec.get("floor_scene") or path.stem.rsplit("-", 2)[-2])  # older ones: the name's
            out[str(rec.get("commit") or path.name[:8])[:8], scene, int(rec["n"])] = rec
        except (OSError, ValueError, UnicodeDecodeError, KeyError, TypeError, AttributeError, IndexError) as exc:
            problems.append(f"{path}: unreadable floor record ({_why(exc)}); its load is not shown")
    return out


def floor_rows(machine: str, data: dict, records: dict | None = None) -> list[dict]:
    """The ``Floor`` benchmark of one asv results file (``benchmarks/bench_protocol.py``):
    per (N, scene), the floor's ms per step (the density and force passes over a fixed
    neighbour list, ``sph_core.bench.floor``), the step's mean ms, its pair interactions
    per second and the step over the floor (None where a track did not run).  ``scene``: a
    key of ``sph_core.bench.floor.SCENES``; results from before the benchmark had that
    parameter are the protocol's.  ``method``: "alternating" where the step was timed
    with the floor on the same states (the ``step_ms`` track exists), else "separate"
    (the floor on the initial state, the step from another benchmark's run);
    ``load_status`` / ``load_why``: the load around the run, from its ``*.floor`` record
    (``records``, :func:`_floor_records`) where that record kept it."""
    found = benchmark_results(data, FLOOR_PREFIX)
    by_key: dict = {}
    for track, column in FLOOR_TRACKS.items():
        res = found.get(track) or {}
        values = res.get("result")
        if not values:
            continue
        for combo, value in zip(_combos(res["params"]), values):
            key = (int(combo[0]), str(combo[1]) if len(combo) > 1 else "protocol")
            by_key.setdefault(key, {})[column] = float(value) if _is_number(value) else None
    commit, date = str(data.get("commit_hash", ""))[:8], pd.to_datetime(data.get("date"), unit="ms")  # as _class_rows
    rows = []
    for (n, scene), v in sorted(by_key.items()):
        load = ((records or {}).get((commit, scene, n)) or {}).get("load")
        rows.append(
            {
                "machine": machine,
                "commit": commit,
                "date": date,
                "n": n,
                "scene": scene,
                **v,
                "method": "alternating" if v.get("step_ms") is not None else "separate",
                "load_status": loadcheck.status(load) if isinstance(load, dict) else "not recorded",
                "load_why": "; ".join(loadcheck.load_reasons(load)),
            }
        )
    return rows


def _threads_problems(threads: pd.DataFrame, problems: list) -> None:
    """The Threads benchmark's runs the thread-scaling table leaves out, and why: no
    timing, taken under load, or run on another thread count than asked for."""
    if threads.empty:
        return
    for (m, c), g in threads.groupby(["machine", "commit"]):
        lost = g[g["status"].isin(["failed", "diverged", "bad samples"]) | g["status"].str.startswith("no samples")]
        loaded = g[g["status"].eq("ok") & g["load_status"].eq("loaded")]
        ran = pd.to_numeric(g["threads"], errors="coerce")
        other = g[g["status"].eq("ok") & ran.notna() & (ran != g["threads_requested"])]
        for what, sel, why in (
            ("no timing", lost, lambda r: r["status"]),
            ("taken under load", loaded, lambda r: r["load_why"]),
            ("ran on another thread count than asked for", other, lambda r: f"recorded {int(r['threads'])}"),
        ):
            if len(sel):
                runs = "; ".join(f"{int(r['threads_requested'])} threads ({why(r)})" for _, r in sel.iterrows())
                problems.append(f"{m}/{c[:8]}: Threads benchmark, {what}, left out of the thread-scaling table: {runs}")


def benchmark_results(data: dict, prefix: str) -> dict:
    """The results of one benchmark class in an asv results file: name (less
    ``prefix``) -> {column: value} (asv's ``result_columns``: result, params, samples...)."""
    cols = data["result_columns"]
    return {k[len(prefix) :]: dict(zip(cols, v)) for k, v in data["results"].items() if k.startswith(prefix)}


def _rows(
    machine: str, data: dict, records: dict, path=None, problems=None, classes=PROTOCOL_CLASSES
) -> list[dict] | None:
    """The runs of one results file (None: not a sphbench results file, or none of
    ``classes``, (benchmark prefix, config) pairs, in it); runs whose samples cannot be
    used are kept with status "bad samples" and named in ``problems``."""
    problems = [] if problems is None else problems
    out, found = [], False
    for prefix, config in classes:
        results = benchmark_results(data, prefix)
        if "track_step_time" in results:
            found = True
            out += _class_rows(machine, data, results, records, config, path, problems)
    return out if found else None


def _best_name(driver: str, info: dict, scene, default_hash: str) -> str:
    """A best-configuration row's driver label, from what its run recorded: ``numba-parallel
    (linear hash)``, with ``, Verlet skin 0.3 h`` where the run had one."""
    label = f"{driver} ({info.get('hash') or default_hash} hash"
    skin = info.get("skin")
    h = scene.get("h") if isinstance(scene, dict) else None
    if _is_number(skin) and skin > 0 and _is_number(h) and h > 0:
        label += f", Verlet skin {skin / h:.2g} h"
    return label + ")"


def _class_rows(machine, data, results, records, config, path, problems) -> list[dict]:
    """One row per parameter combination of a benchmark class: (driver, n), or for the
    Threads benchmark (config "threads") (threads, n) of ``THREADS_DRIVER``."""
    from sph_core.bench.protocol import BEST_CONFIG, THREADS_DRIVER, driver_kind

    commit = data["commit_hash"]
    if not isinstance(commit, str):
        raise TypeError(f"commit_hash is not a string: {commit!r}")
    env = data.get("env_name")
    base = results["track_step_time"]
    combos = _combos(base["params"])

    def value(bench, i):
        r = results.get(bench)
        if r is None or r.get("result") is None:
            return None
        v = r["result"][i]
        return v if _is_number(v) else None

    out = []
    for i, combo in enumerate(combos):
        driver, n = (THREADS_DRIVER, combo[1]) if config == "threads" else combo
        rec = _record_for(records, commit, env, driver, n, f"threads-{combo[0]}" if config == "threads" else config)
        info = rec.get("driver_info") or {}
        samples, bad = None, None
        if base.get("samples") and i < len(base["samples"]) and base["samples"][i]:
            try:
                samples = np.asarray(base["samples"][i], dtype=float).ravel() * 1e3
                bad = _bad_samples(samples)
            except (TypeError, ValueError):
                bad = "per-step samples that are not numbers"
        steps, warmup = value("track_protocol_steps", i), value("track_protocol_warmup", i)
        diverged = value("track_diverged", i)
        if bad is not None:
            status, samples = "bad samples", None
            problems.append(f"{path}: {driver} N={n} (commit {commit[:8]}): {bad}; run left out")
        elif samples is not None:
            status = "ok"
        elif diverged:
            status = "diverged"
        elif base["result"][i] is None or (isinstance(base["result"][i], float) and math.isnan(base["result"][i])):
            status = "skipped" if rec == {} else "failed"
        else:
            status = "no samples (run without --record-samples)"
        arch, is_gpu = _arch(driver, info)
        row = dict(
            machine=machine,
            commit=commit,
            date=pd.to_datetime(data.get("date"), unit="ms"),
            env=env,
            n=int(n),
            kind=rec.get("kind") or driver_kind(driver),
            driver=(
                _best_name(driver, info, rec.get("scene"), BEST_CONFIG[driver]["hash"])
                if config in ("best", "threads") and driver in BEST_CONFIG
                else driver
            ),
            config=config,
            arch=arch,
            is_gpu=is_gpu,
            device=info.get("device"),
            device_type=info.get("device_type"),
            precision=info.get("precision"),
            hash=info.get("hash"),
            threads=info.get("threads", value("track_threads", i)),
            steps=int(steps) if steps is not None else None,
            warmup=int(warmup) if warmup is not None else None,
            status=status,
            samples_ms=samples,
            neighbours_mean=value("track_neighbours_mean", i),
            rho_max_deviation=value("track_rho_max_deviation", i),
            rho_mean_ratio=value("track_rho_mean_ratio", i),
            nan_count=value("track_nan_count", i),
            divergence=rec.get("divergence"),
        )
        for stage in ("grid", "density", "forces", "integrate"):
            row[f"stage_{stage}_ms"] = value(f"track_stage_{stage}_ms", i)
        if samples is not None:
            row.update(
                mean_ms=samples.mean(),
                min_ms=samples.min(),
                max_ms=samples.max(),
                median_ms=float(np.median(samples)),
                std_ms=samples.std(),
                n_samples=samples.size,
            )
        if config == "threads":
            row["threads_requested"] = int(combo[0])
        row["full_protocol"] = row["steps"] == DEFAULT_STEPS and row["warmup"] == DEFAULT_WARMUP
        row["hardware"] = rec.get("hardware")
        # the machine's load around the run (sph_core.machine.loadcheck's rule): "loaded", "quiet",
        # or "load not recorded" (a record from before the load was recorded, or none)
        load = rec.get("load") if isinstance(rec.get("load"), dict) else None
        row.update(load=load, load_status=loadcheck.status(load), load_why="; ".join(loadcheck.load_reasons(load)))
        out.append(row)
    return out


SPHERIC_CONFIG = "spheric-test2"  # the config of benchmarks.common.spheric_run's records


def spheric_benchmarks(results_dir) -> tuple[pd.DataFrame, list[str]]:
    """The asv benchmark ``SphericTest2`` (``benchmarks.common.spheric_run``): one row per
    record of every machine, with its commit, driver and the arch it really ran on, the
    spacing, the fluid and wall particles, the mean ms per step, the wall seconds per
    simulated second, the fluid particle-steps per second and the load around the run."""
    rows, problems = [], []
    results_dir = Path(results_dir)
    if not results_dir.is_dir():
        return pd.DataFrame(), problems
    for mdir in sorted(p for p in results_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
        dates = _commit_dates(mdir)
        for (commit, driver, _, config), by_env in _records(mdir, problems).items():
            if config != SPHERIC_CONFIG:
                continue
            for rec in by_env.values():
                info, scene = rec.get("driver_info") or {}, rec.get("scene") or {}
                arch, is_gpu = _arch(driver, info)
                load = rec.get("load")
                rows.append(
                    {
                        "machine": mdir.name,
                        "commit": commit,
                        "date": dates.get(commit),
                        "driver": driver,
                        "arch": arch,
                        "is_gpu": is_gpu,
                        "threads": info.get("threads"),
                        "dx": _spacing(scene),
                        "n_fluid": info.get("n_fluid"),
                        "n_wall": info.get("n_wall"),
                        "steps": rec.get("steps"),
                        "mean_ms": None if rec.get("diverged") else rec.get("mean_ms"),
                        "wall_s_per_sim_s": rec.get("wall_s_per_sim_s"),
                        "fluid_particle_steps_per_s": rec.get("fluid_particle_steps_per_s"),
                        "diverged": bool(rec.get("diverged")),
                        "divergence": rec.get("divergence"),
                        "cpu": (rec.get("hardware") or {}).get("cpu"),
                        "load_status": loadcheck.status(load) if isinstance(load, dict) else "not recorded",
                    }
                )
    return pd.DataFrame(rows), problems


def _spacing(scene: dict) -> float | None:
    """A scene record's particle spacing (m): h times its spacing factor, rounded."""
    h, f = scene.get("h"), scene.get("spacing_factor")
    return round(float(h) * float(f), 9) if _is_number(h) and _is_number(f) else None


def _commit_dates(mdir: Path) -> dict:
    """{commit[:8]: its commit date} from the asv results files of a machine folder."""
    out = {}
    for path in mdir.glob("*.json"):
        if path.name == "machine.json":
            continue
        try:
            data = json.loads(path.read_text())
            out[str(data["commit_hash"])[:8]] = results_date(data)[0]  # a wrong date: NaT
        except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError):
            continue  # the protocol's loader names unreadable files
    return out
