"""How busy the machine was around a measurement, and the one rule that calls it loaded.

:class:`Monitor` records, around one protocol run, the ``load`` field of its record::

    {"cores": 2, "rule": RULE, "own": OWN,
     "before": {"load1": 0.4, "steal": 0.0, "others": 0.02, "window_s": 0.2},
     "during": {"steal": 0.0, "others": 0.01, "wall_s": 3.1},
     "after":  {"load1": 1.1, "steal": 0.0, "others": 0.02, "window_s": 0.2}}

``load1``: the 1-minute load average (``os.getloadavg``); ``steal``: the share of all CPU
time the hypervisor took (``/proc/stat`` through psutil); ``others``: the share of all
CPU time (every logical core) that processes other than this one and its children used (a
peer code run in a child process is the run's own work, not another's load).  ``before`` and
``after`` are short windows just before and after the run; ``during`` is the timed steps.
A value that cannot be read here is ``None``.

The rule (:func:`load_reasons`, :func:`is_loaded`; used by the protocol's callers,
``sphbench bench`` and the report, and by nothing else):

* other processes used more than 25 % of the machine's CPU time while the steps were
  timed (for a check before a run, or timed steps under 0.5 s, too short for the
  kernel's 10 ms CPU-time ticks: in the window before it), or
* steal took more than 5 % of the CPU time in any window, or
* only where the CPU shares could not be read: a 1-minute load average above half the
  logical cores before the run.

The load average alone does not decide where the shares are known: it counts this
suite's own work (asv runs the protocol runs back to back, each keeping the cores busy
for up to minutes), so it would call every run after the first loaded.  This module
imports no driver: the analysis uses it on stored records.
"""

from __future__ import annotations

import os
import time

OTHERS_MAX = 0.25  # share of the machine's CPU time taken by other processes
STEAL_MAX = 0.05  # share of the CPU time stolen by the hypervisor
LOADAVG_MAX_PER_CORE = 0.5  # 1-minute load average per logical core (fallback only)
WINDOW_S = 0.2  # the windows before and after a run
MIN_TIMED_S = 0.5  # timed steps shorter than this: too few clock ticks for shares

# what the shares take as the run's own CPU time (a record without "own" is older: it counted
# child processes, a peer's run among them, as other processes)
OWN = "this process and its children"

RULE = (
    f"loaded: other processes used > {OTHERS_MAX:.0%} of the machine's CPU time during the "
    f"timed steps (timed steps under {MIN_TIMED_S:g} s: in the {WINDOW_S:g} s before them), or "
    f"steal > {STEAL_MAX:.0%} of the CPU time before, during or after them "
    f"(where these could not be read: 1-minute load average > {LOADAVG_MAX_PER_CORE:g} x the "
    "logical cores before the run)"
)


def _loadavg() -> float | None:
    try:
        return float(os.getloadavg()[0])
    except (OSError, AttributeError):  # not on this OS
        return None


def _counters() -> dict | None:
    """Machine-wide busy and steal CPU seconds (all cores), and the CPU seconds of this
    process and its children (:func:`_own_cpu`)."""
    try:
        import psutil

        t = psutil.cpu_times()
        own = _own_cpu(psutil.Process())
    except Exception:  # noqa: BLE001 - no psutil, or no /proc: the shares are not recorded
        return None
    busy = sum(getattr(t, k, 0.0) for k in ("user", "nice", "system", "irq", "softirq"))
    steal = getattr(t, "steal", None)
    idle = t.idle + getattr(t, "iowait", 0.0)
    return {"busy": busy, "steal": steal, "total": busy + idle + (steal or 0.0), "own": own}


def _own_cpu(proc) -> float:
    """CPU seconds (user + system) of ``proc`` and of every process it started: its live
    descendants' own, and the waited-for children's of each (``children_user`` /
    ``children_system``), so a child's time is counted once whether it is running or done."""
    import psutil

    procs = [proc]
    try:
        procs += proc.children(recursive=True)
    except psutil.Error:
        pass
    total = 0.0
    for p in procs:
        try:
            t = p.cpu_times()
        except psutil.Error:  # it ended between the listing and the reading
            continue
        total += t.user + t.system + getattr(t, "children_user", 0.0) + getattr(t, "children_system", 0.0)
    return total


def _shares(a: dict | None, b: dict | None) -> dict:
    """Steal and other processes' shares of the CPU time between two counter readings."""
    if a is None or b is None or b["total"] <= a["total"]:
        return {"steal": None, "others": None}
    total = b["total"] - a["total"]
    others = (b["busy"] - a["busy"] - (b["own"] - a["own"])) / total
    steal = (b["steal"] - a["steal"]) / total if a["steal"] is not None and b["steal"] is not None else None
    return {"steal": None if steal is None else min(max(steal, 0.0), 1.0), "others": min(max(others, 0.0), 1.0)}


def logical_cores() -> int:
    try:
        import psutil

        return int(psutil.cpu_count(logical=True) or os.cpu_count() or 1)
    except Exception:  # noqa: BLE001
        return int(os.cpu_count() or 1)


def window(seconds: float = WINDOW_S) -> dict:
    """The load right now: 1-minute load average, steal and other processes' shares over
    ``seconds`` (this call sleeps that long)."""
    load1 = _loadavg()
    a = _counters()
    time.sleep(seconds)
    return {"load1": load1, **_shares(a, _counters()), "window_s": seconds}


class Monitor:
    """``before()`` just before the run, ``start()`` / ``stop()`` around the timed steps,
    ``after()`` once it is done: then ``record()`` is the run's ``load`` field."""

    def __init__(self, seconds: float = WINDOW_S):
        self.seconds = seconds
        self.load = {"cores": logical_cores(), "rule": RULE, "own": OWN, "before": None, "during": None, "after": None}
        self._t0 = self._c0 = None

    def before(self) -> dict:
        self.load["before"] = window(self.seconds)
        return self.load["before"]

    def start(self) -> None:
        self._t0, self._c0 = time.perf_counter(), _counters()

    def stop(self) -> None:
        if self._t0 is not None:
            wall = time.perf_counter() - self._t0
            # the kernel counts CPU time in ticks (10 ms): a shorter run has no usable shares
            shares = _shares(self._c0, _counters()) if wall >= MIN_TIMED_S else {"steal": None, "others": None}
            self.load["during"] = {**shares, "wall_s": wall}

    def after(self) -> dict:
        self.load["after"] = window(self.seconds)
        return self.load["after"]

    def record(self) -> dict:
        return self.load


def _num(part, key):
    v = part.get(key) if isinstance(part, dict) else None
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and v == v else None


def load_reasons(load: dict | None, cores: int | None = None) -> list[str]:
    """Why a run counts as loaded under the rule above (empty: it does not, or its load
    was not recorded).  ``load``: a record's ``load`` field, or just ``{"before": window()}``
    for a check before a run; ``cores``: logical cores (default: the field's ``cores``)."""
    if not isinstance(load, dict):
        return []
    cores = cores or (int(load["cores"]) if _num(load, "cores") else None)
    # the timed steps decide; without them (a check before a run, or steps too short to
    # measure) the window before does
    others, where = _num(load.get("during"), "others"), "during the timed steps"
    if others is None:
        others, where = _num(load.get("before"), "others"), "just before the run"
    why = []
    if others is not None and others > OTHERS_MAX:
        why.append(f"other processes used {others:.0%} of the CPU time {where}")
    for name in ("before", "during", "after"):
        steal = _num(load.get(name), "steal")
        if steal is not None and steal > STEAL_MAX:
            why.append(
                f"steal {steal:.0%} of the CPU time {name} the run"
                if name != "during"
                else f"steal {steal:.0%} of the CPU time during the timed steps"
            )
    load1 = _num(load.get("before"), "load1")
    if others is None and load1 is not None and cores and load1 > LOADAVG_MAX_PER_CORE * cores:
        why.append(
            f"1-minute load average {load1:.2f} on {cores} logical cores before the run "
            "(the CPU shares could not be read)"
        )
    return why


def is_loaded(load: dict | None, cores: int | None = None) -> bool:
    """True when the run was taken under load (:func:`load_reasons`); a record without a
    ``load`` field (older results) is "load not recorded", never loaded."""
    return bool(load_reasons(load, cores))


NOT_COMPARABLE = "not comparable (the run's own child process was counted as other load)"


def status(load, children: bool = False) -> str:
    """ "loaded", "quiet" or "load not recorded".  ``children``: the run did its work in
    child processes (a peer's); a record whose check took only its own process's CPU as
    the run's (no ``own`` entry, the older records) counted that work as other load, and
    reads :data:`NOT_COMPARABLE`."""
    if not isinstance(load, dict):
        return "load not recorded"
    if children and "own" not in load:
        return NOT_COMPARABLE
    return "loaded" if is_loaded(load) else "quiet"


def describe(part: dict | None) -> str:
    """One window or the timed steps in a few words (for warnings and the report)."""
    if not isinstance(part, dict):
        return "not recorded"
    bits = []
    if _num(part, "load1") is not None:
        bits.append(f"1-min load average {part['load1']:.2f}")
    if _num(part, "others") is not None:
        bits.append(f"other processes {part['others']:.0%} of the CPU")
    if _num(part, "steal") is not None:
        bits.append(f"steal {part['steal']:.0%}")
    return ", ".join(bits) or "not recorded"
