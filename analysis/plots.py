"""Every figure of the report, in one shared style (Agg backend: works headless)."""

from __future__ import annotations

import textwrap

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from . import published  # noqa: E402
from .tables import label  # noqa: E402

FRAME_MS = 1000.0 / 60.0  # one 60 fps frame
STEP_BUDGET_MS = 5.0  # 3.3 steps of 0.005 s per 60 fps frame (thesis 4.2.2)
STYLE = {
    "figure.figsize": (9.0, 5.2),
    "figure.dpi": 110,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "legend.fontsize": 8.5,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
}


def _reference_lines(ax):
    ax.axhline(FRAME_MS, color="0.3", ls="--", lw=1, label="16.6 ms: one 60 fps frame")
    ax.axhline(STEP_BUDGET_MS, color="0.5", ls=":", lw=1.2, label="5 ms: real time at 3.3 steps of 0.005 s per frame")


def _fit_labels(fig):
    """Wrap an axis label longer than its axis (at about 0.6 em per character) onto more
    lines, so that no label is cut off at the figure's edge."""
    for ax in fig.axes:
        box = ax.get_position()
        for axis_label, length in (
            (ax.yaxis.label, box.height * fig.get_figheight()),
            (ax.xaxis.label, box.width * fig.get_figwidth()),
        ):
            text = axis_label.get_text()
            fits = max(int(length * 72 / (0.6 * axis_label.get_fontsize())), 10)  # characters
            if text and "\n" not in text and len(text) > fits:
                axis_label.set_text(textwrap.fill(text, fits))


def _save(fig, path):
    """Lay out, fit the labels, and save with every label inside the image."""
    fig.tight_layout()
    _fit_labels(fig)
    fig.tight_layout()
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def bars(sel: pd.DataFrame, kinds, title: str, path, log: bool = False, thesis: bool = True):
    """Mean ms per step per N (bars), min-max whiskers, thesis values beside ours."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots()
        sub = sel[sel["kind"].isin(kinds)]
        series = [(label(d, a), g.set_index("n")) for (d, a), g in sub.groupby(["driver", "arch"], dropna=False)]
        ref = published.thesis_tables()
        if thesis:
            for impl in ("cpu", "gpu"):
                if impl in kinds:
                    t = ref[ref["implementation"] == impl].set_index("particles")
                    series.append((f"thesis {impl.upper()} (Moraitou 2026)", t))
        ns = sorted(set().union(*[set(s.index) for _, s in series])) if series else []
        width = 0.8 / max(len(series), 1)
        x = np.arange(len(ns))
        for k, (name, s) in enumerate(series):
            s = s.reindex(ns)
            err = np.vstack([s["mean_ms"] - s["min_ms"], s["max_ms"] - s["mean_ms"]])
            hatch = "//" if name.startswith("thesis") else None
            ax.bar(
                x + (k - (len(series) - 1) / 2) * width,
                s["mean_ms"],
                width,
                yerr=err,
                capsize=2,
                label=name,
                hatch=hatch,
                alpha=0.9 if hatch is None else 0.45,
                error_kw={"lw": 0.8},
            )
        _reference_lines(ax)
        ax.set_xticks(x, [f"{n:,}" for n in ns])
        ax.set_xlabel("particles")
        ax.set_ylabel("time per step [ms] (mean; whiskers min-max)")
        if log:
            ax.set_yscale("log")
        ax.set_title(title)
        ax.legend(loc="upper left")
        return _save(fig, path)


def speedup(table: pd.DataFrame, title: str, path):
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots()
        for col, marker in (
            ("faithful: numba-serial / taichi-hostsort", "o"),
            ("best: fastest CPU / fastest GPU", "s"),
            ("thesis speedup", "^"),
        ):
            if col in table:
                ax.plot(
                    table.index,
                    table[col],
                    marker=marker,
                    label=col if col != "thesis speedup" else "thesis (Moraitou 2026)",
                )
        # the GPU code on a CPU (tables.speedup's labelled columns): dashed, never a GPU pair
        for col in table.columns:
            if col.startswith("numba-serial / "):
                ax.plot(table.index, table[col], marker="x", ls="--", label=f"{col} (GPU code on a CPU)")
        ax.axhline(1.0, color="0.4", lw=1, ls="--", label="1x: no speedup")
        ax.set_xscale("log")
        ax.set_xlabel("particles")
        ax.set_ylabel("speedup (CPU mean / GPU mean)")
        ax.set_title(title)
        ax.legend()
        return _save(fig, path)


def commits(table: pd.DataFrame, title: str, path):
    """Mean ms per step per commit (x: commits in date order, labelled hash and date)."""
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots()
        order = table.sort_values("date").drop_duplicates("commit8")
        pos = {c: i for i, c in enumerate(order["commit8"])}
        for (machine, n, name), g in table.groupby(["machine", "n", "driver_arch"]):
            g = g.sort_values("date")
            ax.plot([pos[c] for c in g["commit8"]], g["mean_ms"], marker="o", label=f"{name}, N={n:,} ({machine})")
        ax.set_xticks(range(len(pos)), [f"{c}\n{d:%Y-%m-%d %H:%M}" for c, d in zip(order["commit8"], order["date"])])
        ax.set_xlim(-0.5, max(len(pos) - 0.5, 0.5))
        ax.set_yscale("log")
        ax.set_xlabel("commit (date)")
        ax.set_ylabel("mean time per step [ms]")
        ax.set_title(title)
        ax.legend(fontsize=7.5, loc="center left", bbox_to_anchor=(1.01, 0.5))
        return _save(fig, path)


def thread_scaling(table: pd.DataFrame, title: str, path):
    """Thread scaling (:func:`analysis.tables.thread_scaling`): mean ms per step (left)
    and the speedup over 1 thread beside the ideal one (right, log-log), against the threads."""
    with plt.rc_context(STYLE):
        fig, (left, right) = plt.subplots(1, 2, figsize=(9.0, 4.2))
        k = table.index.to_numpy()
        left.plot(k, table["mean ms per step"], marker="o", label="measured (mean)")
        left.set_ylabel("time per step [ms] (mean)")
        left.set_ylim(bottom=0)
        speedup = table["speedup over 1 thread"]
        if speedup.notna().any():
            right.plot(k, speedup, marker="o", label="measured")
        right.plot(k, k, color="0.4", ls="--", lw=1, label="ideal (speedup = threads)")
        right.set_ylabel("speedup over 1 thread")
        right.set_yscale("log", base=2)  # log-log: the ideal speedup is a straight line
        right.set_yticks(k, [str(t) for t in k])
        for ax in (left, right):
            ax.set_xscale("log", base=2)
            ax.set_xticks(k, [str(t) for t in k])
            ax.minorticks_off()
            ax.set_xlabel("threads")
            ax.legend(loc="best")
        fig.suptitle(textwrap.fill(title, 90), fontsize=11)  # a long machine name: two lines
        return _save(fig, path)
