"""Every table of the report: small pure functions of the tidy frame."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import optimize, stats

from sph_core.bench.protocol import PROTOCOL_N
from sph_core.machine.devices import is_software_label

from . import published


def label(driver: str, arch) -> str:
    """A driver with the arch it really used; a run of the GPU code on a CPU (Taichi's
    CPU backend, a software Vulkan device) says so."""
    if not arch or arch == "cpu":
        return driver
    if arch in ("taichi/x64", "taichi/arm64"):
        return f"{driver} [{arch}, CPU backend]"
    if is_software_label(arch):
        return f"{driver} [{arch}, not a GPU]"
    return f"{driver} [{arch}]"


def gpu_rows(sel: pd.DataFrame) -> pd.DataFrame:
    """The GPU drivers' runs that ran on a GPU (``is_gpu``): the only ones in a GPU pair."""
    return sel[(sel["kind"] == "gpu") & sel["is_gpu"].astype(bool)]


def gpu_code_on_cpu_rows(sel: pd.DataFrame) -> pd.DataFrame:
    """The GPU drivers' runs on a CPU (taichi/x64, software Vulkan): labelled rows of their own."""
    return sel[(sel["kind"] == "gpu") & ~sel["is_gpu"].astype(bool)]


def ok_rows(frame: pd.DataFrame, full: bool = True) -> pd.DataFrame:
    if frame.empty:
        return frame
    sel = frame[frame["status"].eq("ok")]
    return sel[sel["full_protocol"]] if full else sel


def quiet(frame: pd.DataFrame) -> pd.DataFrame:
    """The runs not taken under load (``load_status``, :func:`sph_core.machine.loadcheck.status`):
    quiet ones and those whose load was not recorded (older results)."""
    if frame.empty or "load_status" not in frame:
        return frame
    return frame[frame["load_status"] != "loaded"]


def headline(frame: pd.DataFrame) -> tuple[pd.DataFrame, list]:
    """The runs the report's tables and summary show: per machine, the newest commit of
    its full-protocol runs not taken under load; a machine without any such run shows
    its newest shortened ones (returned second: those machines, to be warned about)."""
    full, anyok = quiet(ok_rows(frame, full=True)), quiet(ok_rows(frame, full=False))
    if anyok.empty:
        return anyok, []
    short = sorted(set(anyok["machine"]) - set(full["machine"]))
    return latest(pd.concat([full, anyok[anyok["machine"].isin(short)]])), short


def latest(frame: pd.DataFrame) -> pd.DataFrame:
    """Per machine, the rows of its most recent commit (by commit date)."""
    if frame.empty:
        return frame
    keep = []
    for _, g in frame.groupby("machine"):
        last = g.sort_values("date", na_position="first")["commit"].iloc[-1]  # undated: never the newest
        keep.append(g[g["commit"] == last])
    return pd.concat(keep)


def _driver_table(sel: pd.DataFrame, kind: str, thesis_impl: str) -> pd.DataFrame:
    thesis = published.thesis_tables()
    thesis = thesis[thesis["implementation"] == thesis_impl].set_index("particles")
    sub = sel[sel["kind"] == kind]
    table = pd.DataFrame(index=pd.Index(sorted(set(PROTOCOL_N) | set(sub["n"])), name="particles"))
    for (driver, arch), g in sub.groupby(["driver", "arch"], dropna=False):
        g = g.set_index("n")
        name = label(driver, arch)
        for stat in ("mean", "min", "max"):
            table[f"{name} {stat} ms"] = g[f"{stat}_ms"]
    for stat in ("mean", "min", "max"):
        table[f"thesis {thesis_impl.upper()} {stat} ms"] = thesis[f"{stat}_ms"]
    return table


def table_cpu(sel: pd.DataFrame) -> pd.DataFrame:
    """Thesis Table 1 layout: CPU drivers, mean/min/max ms per step, beside the thesis's CPU."""
    return _driver_table(sel, "cpu", "cpu")


def table_gpu(sel: pd.DataFrame) -> pd.DataFrame:
    """Thesis Table 2 layout: GPU drivers (with the arch they ran on), beside the thesis's GPU."""
    return _driver_table(sel, "gpu", "gpu")


def speedup(sel: pd.DataFrame) -> pd.DataFrame:
    """CPU mean / GPU mean per N: the thesis-faithful pair and the best pair, from runs
    on a GPU only.  The GPU code run on a CPU (taichi/x64, software Vulkan) gets its own
    labelled column, ``numba-serial / <taichi-hostsort [arch, ...]>``, never the GPU pair's."""
    thesis = published.thesis_speedup().set_index("particles")["speedup"]
    rows = []
    for n, g in sel.groupby("n"):
        row = {"particles": n, "thesis speedup": thesis.get(n)}
        cpu, gpu, oncpu = g[g["kind"] == "cpu"], gpu_rows(g), gpu_code_on_cpu_rows(g)
        serial = cpu[cpu["driver"] == "numba-serial"]
        hostsort = gpu[gpu["driver"] == "taichi-hostsort"]
        if len(serial) and len(hostsort):
            h = hostsort.loc[hostsort["mean_ms"].idxmin()]
            row["faithful: numba-serial / taichi-hostsort"] = serial["mean_ms"].iloc[0] / h["mean_ms"]
            row["faithful GPU arch"] = h["arch"]
        if len(cpu) and len(gpu):
            c = cpu.loc[cpu["mean_ms"].idxmin()]
            q = gpu.loc[gpu["mean_ms"].idxmin()]
            row["best: fastest CPU / fastest GPU"] = c["mean_ms"] / q["mean_ms"]
            row["best pair"] = f"{c['driver']} / {label(q['driver'], q['arch'])}"
        if len(serial):
            for _, r in oncpu[oncpu["driver"] == "taichi-hostsort"].iterrows():
                row[f"numba-serial / {label(r['driver'], r['arch'])}"] = serial["mean_ms"].iloc[0] / r["mean_ms"]
        rows.append(row)
    return pd.DataFrame(rows).set_index("particles") if rows else pd.DataFrame()


def comparison(sel: pd.DataFrame, n: int = 75000) -> pd.DataFrame:
    """Our times and speedups at 75,000 particles beside the 2023 paper and the thesis."""
    pub = published.published_figures()
    g = sel[sel["n"] == n]
    if g.empty:
        return pd.DataFrame()
    by_driver = g.set_index("driver")

    def ms(driver):
        return float(by_driver.loc[[driver], "mean_ms"].min()) if driver in by_driver.index else np.nan

    cpu = g[g["kind"] == "cpu"]
    gpu = gpu_rows(g)
    hostsort = gpu[gpu["driver"] == "taichi-hostsort"]
    ours = {}  # the GPU pairs where a GPU ran: (CPU ms, GPU ms, arch, CPU run, GPU run)
    if len(hostsort):
        h = hostsort.loc[hostsort["mean_ms"].idxmin()]
        ours["ours, faithful (numba-serial vs taichi-hostsort)"] = (
            ms("numba-serial"),
            float(h["mean_ms"]),
            h["arch"],
            "numba-serial",
            label(h["driver"], h["arch"]),
        )
    if len(gpu):
        q = gpu.loc[gpu["mean_ms"].idxmin()]
        c = cpu.loc[cpu["mean_ms"].idxmin()] if len(cpu) else None
        ours["ours, best (fastest CPU vs fastest GPU driver, each in its best configuration)"] = (
            float(c["mean_ms"]) if c is not None else np.nan,
            float(q["mean_ms"]),
            q["arch"],
            c["driver"] if c is not None else "",
            label(q["driver"], q["arch"]),
        )
    if len(cpu):  # the fastest CPU run, in whichever configuration was fastest
        c = cpu.loc[cpu["mean_ms"].idxmin()]
        ours["ours, fastest CPU run (best measured configuration)"] = (
            float(c["mean_ms"]),
            np.nan,
            None,
            c["driver"],
            "",
        )
    # the GPU code on a CPU: its own labelled rows, not a GPU pair
    for _, r in gpu_code_on_cpu_rows(g).sort_values(["driver", "arch"]).iterrows():
        ours[f"ours, GPU code on a CPU: numba-serial vs {label(r['driver'], r['arch'])}"] = (
            ms("numba-serial"),
            float(r["mean_ms"]),
            r["arch"],
            "numba-serial",
            label(r["driver"], r["arch"]),
        )
    theirs = {}
    for source, sub in pub[pub["particles"] == n].groupby("source"):
        s = sub.set_index("implementation")["ms_per_step"]
        theirs[source] = (float(s["cpu"]), float(s["gpu"]))
    rows = []
    for name, (c, q, arch, cpu_run, gpu_run) in ours.items():
        # no GPU pair in a row (the fastest CPU run alone): its GPU cells stay empty (None)
        row = {
            "": name,
            "CPU run": cpu_run,
            "CPU ms": c,
            "GPU run": gpu_run or None,
            "GPU ms": q,
            "GPU arch": arch,
            "speedup": c / q,
        }
        for source, (tc, tg) in theirs.items():
            row[f"CPU / {source}"] = c / tc
            row[f"GPU / {source}"] = q / tg
        rows.append(row)
    for source, (tc, tg) in theirs.items():  # the references the ratios divide by
        hr = source.startswith("hrytsyshyn")
        rows.append(
            {
                "": source,
                "CPU run": "undocumented" if hr else "single-threaded C#",
                "CPU ms": tc,
                "GPU run": "compute shaders, hardware undocumented"
                if hr
                else "HLSL compute shaders, Intel UHD (integrated), CPU-side sort",
                "GPU ms": tg,
                "GPU arch": "undocumented" if hr else "Intel UHD (integrated)",
                "speedup": tc / tg,
            }
        )
    return pd.DataFrame(rows).set_index("")


def statistics(sel: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    """Per run: mean with a 95% bootstrap CI, median, std, stage times, accuracy tracks."""
    rows = []
    for _, r in sel.sort_values(["machine", "driver", "n"]).iterrows():
        s = r["samples_ms"]
        ci = stats.bootstrap(
            (s,), np.mean, n_resamples=999, confidence_level=0.95, random_state=np.random.default_rng(seed)
        ).confidence_interval
        rows.append(
            {
                "machine": r["machine"],
                "commit": r["commit"][:8],
                "driver": label(r["driver"], r["arch"]),
                "precision": r["precision"],
                "hash": r["hash"],
                "particles": r["n"],
                "steps": r["steps"],
                "warmup": r["warmup"],
                "mean ms": r["mean_ms"],
                "mean 95% CI low": ci.low,
                "mean 95% CI high": ci.high,
                "median ms": r["median_ms"],
                "std ms": r["std_ms"],
                "min ms": r["min_ms"],
                "max ms": r["max_ms"],
                "grid ms": r["stage_grid_ms"],
                "density ms": r["stage_density_ms"],
                "forces ms": r["stage_forces_ms"],
                "integrate ms": r["stage_integrate_ms"],
                "neighbours": r["neighbours_mean"],
                "max |rho/rho0-1|": r["rho_max_deviation"],
                "NaN": r["nan_count"],
            }
        )
    return pd.DataFrame(rows)


def scaling(sel: pd.DataFrame, n_min: int = 10000) -> pd.DataFrame:
    """Fitted exponent b of mean_ms = a N^b for N >= n_min, per driver (scipy curve_fit)."""
    rows = []
    for (driver, arch), g in sel[sel["n"] >= n_min].groupby(["driver", "arch"], dropna=False):
        if len(g) < 3:
            continue
        x, y = g["n"].to_numpy(float), g["mean_ms"].to_numpy(float)
        (loga, b), cov = optimize.curve_fit(lambda lx, la, b: la + b * lx, np.log(x), np.log(y))
        per_particle = y / x * 1e6
        rows.append(
            {
                "driver": label(driver, arch),
                "exponent b": b,
                "b std": float(np.sqrt(cov[1, 1])),
                f"ns/particle/step at {int(x.min())}": per_particle[np.argmin(x)],
                f"ns/particle/step at {int(x.max())}": per_particle[np.argmax(x)],
            }
        )
    return pd.DataFrame(rows)


def hardware(frame: pd.DataFrame, machines: dict) -> pd.DataFrame:
    """Hardware and software of every machine in the results, as recorded."""
    rows = []
    for name, m in sorted(machines.items()):
        hw = (
            next((h for h in frame[frame["machine"] == name]["hardware"] if isinstance(h, dict)), {})
            if not frame.empty
            else {}
        )
        pk = hw.get("packages", {})
        rows.append(
            {
                "machine": name,
                "cpu": m.get("cpu_model") or m.get("cpu"),
                "cores": m.get("num_cpu"),
                "ram GiB": round(int(m["ram"]) / 2**30, 1) if str(m.get("ram", "")).isdigit() else m.get("ram"),
                "os": m.get("os"),
                "gpu": m.get("gpu"),
                "gpu memory": m.get("gpu_memory"),
                "gpu driver": m.get("gpu_driver"),
                "taichi arch": m.get("taichi_arch"),
                "vulkan devices": m.get("vulkan_devices", "not recorded"),
                "numba threading": m.get("numba_threading_layer"),
                "numba threads": m.get("numba_threads"),
                "python": hw.get("python"),
                "numba": pk.get("numba"),
                "taichi": pk.get("taichi"),
                "numpy": pk.get("numpy"),
            }
        )
    return pd.DataFrame(rows).set_index("machine") if rows else pd.DataFrame()


def across_commits(frame: pd.DataFrame, ns=(75000, 1000)) -> pd.DataFrame:
    """Mean ms per step of every driver at the given N for every commit (full protocol only)."""
    sel = ok_rows(frame)
    sel = sel[sel["n"].isin(ns)]
    if sel.empty:
        return pd.DataFrame()
    out = sel.assign(
        commit8=sel["commit"].str[:8], driver_arch=[label(d, a) for d, a in zip(sel["driver"], sel["arch"])]
    )
    return (
        out[["machine", "date", "commit8", "driver_arch", "n", "mean_ms", "median_ms"]]
        .sort_values(["machine", "n", "driver_arch", "date"])
        .reset_index(drop=True)
    )


def across_machines(sel: pd.DataFrame, n: int = 75000) -> pd.DataFrame:
    """One row per (machine, driver) at N: the combined comparison keyed by hardware."""
    g = sel[sel["n"] == n]
    if g.empty:
        return pd.DataFrame()
    return g.assign(driver_arch=[label(d, a) for d, a in zip(g["driver"], g["arch"])]).pivot_table(
        index="driver_arch", columns="machine", values="mean_ms"
    )


def thread_runs(threads: pd.DataFrame, machine: str) -> pd.DataFrame:
    """The Threads benchmark's runs a machine's thread-scaling table shows: its newest
    commit's timed runs not taken under load that ran on the thread count asked for;
    full-protocol runs where it has any, else its shortened ones (``full_protocol``
    False says so)."""
    if threads.empty:
        return threads
    sel = quiet(threads[(threads["machine"] == machine) & threads["status"].eq("ok")])
    ran = pd.to_numeric(sel["threads"], errors="coerce")
    sel = sel[ran.isna() | (ran == sel["threads_requested"])]
    full = sel[sel["full_protocol"].astype(bool)]
    return latest(full if len(full) else sel)


def thread_scaling(runs: pd.DataFrame) -> pd.DataFrame:
    """Thread scaling (runs: :func:`thread_runs`): per thread count k, the mean ms per
    step (the protocol's statistic, a Verlet list's rebuilds included), the speedup over 1
    thread (mean at 1 / mean at k) and the parallel
    efficiency (speedup / k), indexed by the threads; the last two are empty without a
    1-thread run."""
    if runs.empty:
        return pd.DataFrame()
    g = runs.sort_values(["threads_requested", "date"], na_position="first").drop_duplicates(
        "threads_requested", keep="last"
    )
    k = g["threads_requested"].astype(int).to_numpy()
    ms = g["mean_ms"].astype(float).to_numpy()
    one = ms[k == 1][0] if (k == 1).any() else np.nan
    return pd.DataFrame(
        {"mean ms per step": ms, "speedup over 1 thread": one / ms, "parallel efficiency": one / ms / k},
        index=pd.Index(k, name="threads"),
    )
