"""Where sweep cases run, and where their records go.

A sweep is a list of independent cases.  ``Serial`` runs them one after another in
this process (debugging, and the tests' oracle); ``DaskEngine`` runs one Dask task
per case on a Dask distributed cluster: a ``LocalCluster`` sized to this machine
(``local``) or an existing scheduler (``connect``), which may be fed by
``dask worker`` processes on other machines or by dask-jobqueue on a batch system.

The record of a case is written by the client alone, never by a worker: a task
returns the record, and ``RecordStore.write`` puts it in place atomically (a hidden
temporary file in the output folder, linked to its final name) and once (an
existing record is never replaced).  So a worker needs no shared file system, a
worker that dies mid-case leaves nothing behind, and a case that Dask runs again
after losing its worker is still recorded once.

Worker deaths are Dask's business: the scheduler reschedules the case of a lost
worker on another one and gives up after ``distributed.scheduler.allowed-failures``
deaths with ``KilledWorker``, which the sweep records as a crashed case.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import stat
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator

from sph_core.safeio import show

STATUSES = ("ok", "diverged", "crashed")


class OutputError(Exception):
    """The output folder cannot be written."""


class EngineError(Exception):
    """The engine cannot go on (no scheduler, a worker running other code, ...)."""


class InputError(EngineError):
    """A Dask-facing input that cannot work (a scheduler file, an address that does not
    answer, more workers than cores): found before anything waits."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def record_problem(rec, case_id: str) -> str | None:
    """Why ``rec`` (parsed JSON) is not a usable record of case ``case_id``; None if it is."""
    if not isinstance(rec, dict):
        return f"not a JSON object but {type(rec).__name__}"
    for key in ("id", "case", "status"):
        if key not in rec:
            return f"no {key!r}"
    if rec["status"] not in STATUSES:
        return f"unknown status {rec['status']!r}"
    if rec["id"] != case_id:
        return f"the record of case {rec['id']!r}"
    return None


def has_record(folder: str, case_id: str) -> bool:
    """Whether a usable record of ``case_id`` is in ``folder`` (read only: nothing is
    moved; a truncated or foreign one is no record, and its case runs again)."""
    path = os.path.join(folder, case_id + ".json")
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            return False
        with open(path, encoding="utf-8") as f:
            return record_problem(json.load(f), case_id) is None
    except (OSError, ValueError):
        return False


class RecordStore:
    """One JSON record per case in ``folder`` (``<case id>.json``).

    Checks on creation that ``folder`` can be written (``OutputError`` otherwise); a
    missing ``folder`` is created, but not the folders it goes in (a mistyped path is
    refused, not made). Temporary files are hidden and do not end in ``.json``
    (``.<id>.json.tmp-XXXXXXXX``); records get the mode the umask gives.
    """

    def __init__(self, folder: str, warn: Callable[[str], None] | None = None):
        self.folder = folder
        self.warn = warn or (lambda msg: print(msg, file=sys.stderr, flush=True))
        parent = os.path.dirname(os.path.abspath(folder))
        if not os.path.isdir(folder) and not os.path.exists(folder) and not os.path.isdir(parent):
            raise OutputError(
                f"cannot write to {show(folder)}: the folder it goes in does not exist ({show(parent)}); "
                "create it first, or give another --out"
            )
        try:
            if not os.path.isdir(folder):
                os.mkdir(folder)
            fd, probe = tempfile.mkstemp(prefix=".write-check-", dir=folder)
            os.close(fd)
            os.unlink(probe)
        except OSError as exc:
            raise OutputError(f"cannot write to {show(folder)}: {exc.strerror or exc}") from None
        self.mode = 0o666 & ~_umask()

    def path(self, case_id: str) -> str:
        return os.path.join(self.folder, case_id + ".json")

    def has(self, case_id: str) -> bool:
        """:func:`has_record` of this folder."""
        return has_record(self.folder, case_id)

    def load(self, case_id: str) -> dict | None:
        """The finished record of ``case_id``, or None if there is none.

        A record that cannot be read (truncated, not JSON, no status, another case's) is
        named in one line, moved aside to ``<id>.json.bad`` and treated as missing, so
        its case runs again."""
        path = self.path(case_id)
        try:
            if not stat.S_ISREG(os.stat(path).st_mode):  # a folder, a FIFO (which would block)
                raise IsADirectoryError(errno.EISDIR, "a folder or other non-file where the record should be")
            with open(path, encoding="utf-8") as f:
                rec = json.load(f)
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:
            problem = f"{type(exc).__name__}: {exc.strerror if isinstance(exc, OSError) else exc}"
        else:
            problem = record_problem(rec, case_id)
            if problem is None:
                return rec
        bad = self._aside(path)
        self.warn(f"sweep: unreadable record {path} ({problem}): moved to {bad}, the case runs again")
        return None

    def _aside(self, path: str) -> str:
        """Move the unusable ``path`` (a file or a folder) to a free ``.bad`` name beside
        it (``.bad``, ``.bad.1``, ...: whatever already holds one of those names, a file or a
        folder, is kept); ``OutputError`` where it cannot be moved."""
        for i in range(1000):
            bad = path + (".bad" if i == 0 else f".bad.{i}")
            if os.path.lexists(bad):
                continue
            try:
                os.rename(path, bad)
                return bad
            except FileNotFoundError:
                if not os.path.lexists(path):  # moved meanwhile by another run
                    return bad
                raise
            except OSError as exc:
                if exc.errno in (errno.EEXIST, errno.ENOTEMPTY, errno.EISDIR, errno.ENOTDIR):
                    continue  # taken meanwhile
                raise OutputError(f"cannot move the unreadable record {path} aside: {exc.strerror}") from None
        raise OutputError(f"cannot move the unreadable record {path} aside: {path}.bad ... .bad.999 all exist")

    def write(self, rec: dict) -> bool:
        """Put ``rec`` in place atomically, unless a record of its case exists already
        (then nothing is written and False is returned)."""
        path = self.path(rec["id"])
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.tmp-", dir=self.folder)
        except OSError as exc:  # the folder was removed, or the disk is full
            raise OutputError(f"cannot write the record {show(path)}: {exc.strerror or exc}") from None
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(rec, f)
                f.flush()
                os.fsync(f.fileno())
            os.chmod(tmp, self.mode)
            for _ in range(2):
                try:
                    os.link(tmp, path)  # fails if the record exists: written once
                    return True
                except FileExistsError:
                    # a record of the case (written meanwhile by another run) counts; a
                    # folder or a broken file there is moved aside, and the link tried again
                    if self.load(rec["id"]) is not None:
                        return False
                except OSError:  # a file system without hard links
                    if os.path.exists(path):
                        return False
                    os.replace(tmp, path)
                    return True
            return False
        except OSError as exc:
            raise OutputError(f"cannot write the record {show(path)}: {exc.strerror or exc}") from None
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def is_worker_death(exc: BaseException) -> bool:
    """True for Dask's verdict on a case whose workers all died running it."""
    from distributed import KilledWorker

    return isinstance(exc, KilledWorker)


class Serial:
    """Every case in this process, one after another."""

    label = "in-process (--serial)"

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def run(
        self, fn: Callable[[dict], dict], todo: Iterable[tuple[str, dict]], status: Callable[[int], None] | None = None
    ) -> Iterator[tuple[str, dict | BaseException]]:
        for cid, case in todo:
            if status:
                status(1)
            yield cid, fn(case)


def machine_cores() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def local_size(workers: int | None = None, threads: int | None = None, cores: int | None = None) -> tuple[int, int]:
    """Workers and Numba threads per worker for a local cluster: workers x threads =
    cores; by default one worker on every core, so the cases run one at a time and each
    case's recorded cost is its own (two cases side by side on shared cores inflate each
    other's wall time, and not by the same factor)."""
    cores = cores or machine_cores()
    if workers is None and threads is None:
        workers = 1
    if workers is None:
        workers = max(1, cores // threads)
    if threads is None:
        threads = max(1, cores // workers)
    return workers, threads


LOG_ENV = "SPHBENCH_DASK_LOG"  # a local cluster's workers write their output there


def dask_setup(worker) -> None:
    """Dask preload hook of a local cluster's workers: Ctrl-C in the terminal reaches
    the whole process group, and the client alone handles it (it closes the cluster);
    the worker's output (its log, a dying worker's traceback) goes to the sweep's Dask
    log (``LOG_ENV``), not to the terminal."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    log = os.environ.get(LOG_ENV)
    if log:
        with contextlib.suppress(OSError):
            fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666)
            for target in (1, 2):
                os.dup2(fd, target)
            os.close(fd)


# the loggers of Dask and of what it runs on (the client's, a local cluster's scheduler and
# nannies', asyncio's and tornado's unretrieved errors, warnings)
LOGGERS = ("distributed", "tornado", "bokeh", "asyncio", "py.warnings")


def log_to(path: str) -> None:
    """From now on Dask's log records in this process go to ``path`` (created at the
    first record), not to the terminal; ``LOG_ENV`` sends a local cluster's workers'
    output there too."""
    import logging

    import distributed  # noqa: F401 - its import installs the handlers replaced here

    handler = logging.FileHandler(path, delay=True, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(process)d %(name)s %(levelname)s: %(message)s"))
    for name in list(logging.root.manager.loggerDict):
        if name.split(".")[0] in LOGGERS:
            logger = logging.getLogger(name)
            for h in list(logger.handlers):
                logger.removeHandler(h)
            logger.propagate = True  # Dask's own loggers stop at their handlers: now at the file
    for name in LOGGERS:
        logger = logging.getLogger(name)
        logger.addHandler(handler)
        logger.propagate = False
    logging.captureWarnings(True)
    os.environ[LOG_ENV] = path


def _quiet() -> None:
    """Only errors from Dask's loggers from now on (a cluster closing on Ctrl-C)."""
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)


def worker_env(threads: int) -> dict:
    """The environment of a worker process that runs cases with ``threads`` threads."""
    t = str(threads)
    env = {"NUMBA_NUM_THREADS": t, "TI_CPU_MAX_NUM_THREADS": t, "OMP_NUM_THREADS": t}
    if os.environ.get(LOG_ENV):
        env[LOG_ENV] = os.environ[LOG_ENV]
    return env


def check_local_size(workers: int | None, threads: int | None, cores: int | None = None) -> None:
    """``InputError`` for more worker processes, or more Numba threads per worker, than
    this machine has cores (a local cluster is this machine's)."""
    cores = cores or machine_cores()
    for opt, value, what in (("--workers", workers, "worker processes"), ("--threads", threads, "Numba threads")):
        if value is not None and value > cores:
            raise InputError(f"{opt} {value}: more {what} than the {cores} cores this machine gives this process")


CONNECT_TIMEOUT_S = 10.0  # how long a scheduler has to answer (sweep --connect-timeout)


def scheduler_address(scheduler_file: str) -> str:
    """The address in a Dask scheduler file (``dask scheduler --scheduler-file``), read
    once: ``InputError`` for a file that does not exist, is not JSON, or has no address
    (Dask itself would wait for the file to appear, silently, for ever)."""
    where = f"--scheduler-file {scheduler_file}"
    try:
        with open(scheduler_file, encoding="utf-8") as f:
            info = json.load(f)
    except FileNotFoundError:
        raise InputError(
            f"{where}: no such file (is the scheduler started, with `dask scheduler --scheduler-file FILE`?)"
        ) from None
    except OSError as exc:
        raise InputError(f"{where}: cannot be read: {exc.strerror or exc}") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: not a scheduler file (not JSON: {exc})") from None
    address = info.get("address") if isinstance(info, dict) else None
    if not isinstance(address, str) or not address:
        raise InputError(f'{where}: not a scheduler file (no "address")')
    return address


# a Dask scheduler's address: [tcp:// or tls://]HOST:PORT (a name, IPv4 or [IPv6] host)
ADDRESS = re.compile(
    r"(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?"
    r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?):(?P<port>[0-9]{1,5})"
)
SCHEMES = ("tcp", "tls")


def check_address(address: str, option: str = "--scheduler") -> str:
    """``address`` if it has the form of a Dask scheduler's address (:data:`ADDRESS`, a
    scheme of :data:`SCHEMES`, a port in 1-65535), else ``InputError`` naming it: found
    before anything connects, and said apart from a scheduler that does not answer."""
    m = ADDRESS.fullmatch(address)
    scheme = (m["scheme"] or "tcp").lower() if m else None
    if m is None or scheme not in SCHEMES or not 1 <= int(m["port"]) <= 65535:
        shown = show(address if len(address) <= 80 else address[:80] + "...")
        web = address.lower().startswith(("http://", "https://"))
        web = " (http:// is a web address, such as the dashboard's, not the scheduler's)" if web else ""
        raise InputError(
            f"{option} {shown!r} is not a Dask scheduler address: give tcp://HOST:PORT "
            f"(or tls://HOST:PORT; a scheduler listens on 8786 by default){web}"
        )
    return address


def probe_scheduler(address: str, where: str, timeout: float) -> None:
    """Connect to ``address``, Dask's handshake included, and ask who answers (Dask's
    ``identity``), all within ``timeout`` seconds; ``InputError`` (one line) where nothing
    answers in time, or what answers is not a Dask scheduler (a web server, a listener
    that never speaks, bytes that are no Dask message)."""
    import asyncio

    from distributed.comm import CommClosedError, connect
    from distributed.security import Security

    async def ask():
        comm = await connect(address, timeout=timeout, **Security().get_connection_args("client"))
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    async def bounded():
        return await asyncio.wait_for(ask(), timeout)

    def line(why: str) -> str:
        return " ".join(why.split())[:300]

    try:
        reply = asyncio.run(bounded())
    except (asyncio.TimeoutError, TimeoutError):
        raise InputError(
            f"no Dask scheduler answered at {where} within {timeout:g} s (--connect-timeout): "
            "nothing there completed Dask's handshake in time"
        ) from None
    except CommClosedError as exc:
        raise InputError(
            f"what answers at {where} is not a Dask scheduler: it closed the connection during Dask's handshake "
            f"({line(str(exc))})"
        ) from None
    except OSError as exc:
        raise InputError(
            f"no Dask scheduler answered at {where} within {timeout:g} s (--connect-timeout): "
            f"{line(f'{type(exc).__name__}: {exc}')}"
        ) from None
    except Exception as exc:  # noqa: BLE001 - bytes that are no Dask message: any decoding error
        raise InputError(
            f"what answers at {where} is not a Dask scheduler: its answer is no Dask message "
            f"({line(f'{type(exc).__name__}: {exc}')})"
        ) from None
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise InputError(
            f"what answers at {where} speaks Dask but is not a scheduler (it says it is {kind or 'nothing known'}): "
            "give the scheduler's address"
        )


class DaskEngine:
    """One Dask task per case on a Dask distributed cluster.

    ``retries``: how often a case is tried again after its worker died (Dask's
    ``allowed-failures``, set for a local cluster; an existing scheduler keeps its own
    setting) and after an exception in the task (``Client.submit(retries=...)``).
    A local cluster's workers take one case at a time (``worker-saturation`` 1) when
    there are more cases than twice the threads (Dask queues only such "root" tasks
    on the scheduler; fewer are all handed to workers at once).
    """

    def __init__(self, client, label: str, cluster=None, retries: int = 2, poll_s: float = 0.25):
        self.client, self.label, self.cluster = client, label, cluster
        self.retries, self.poll_s = retries, poll_s

    @classmethod
    def local(cls, workers: int | None = None, threads: int | None = None, retries: int = 2):
        """A LocalCluster of ``workers`` processes, one case at a time each, every case
        with ``threads`` Numba threads (``local_size``)."""
        import dask
        from distributed import Client, LocalCluster

        check_local_size(workers, threads)
        workers, threads = local_size(workers, threads)
        # one case per worker at a time (no case waits behind a busy worker, and a
        # worker that dies takes only its own case with it)
        with dask.config.set(
            {"distributed.scheduler.allowed-failures": retries, "distributed.scheduler.worker-saturation": 1.0}
        ):
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                env=worker_env(threads),
                preload=[__name__],
            )
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            raise
        cores = machine_cores()
        over = "" if workers * threads <= cores else ", more threads than cores"
        label = (
            f"local Dask cluster: {workers} worker{'s' * (workers > 1)} x {threads} "
            f"Numba thread{'s' * (threads > 1)} ({cores} cores{over})"
        )
        return cls(client, label, cluster, retries)

    @classmethod
    def connect(
        cls,
        address: str | None = None,
        scheduler_file: str | None = None,
        retries: int = 2,
        timeout: float = CONNECT_TIMEOUT_S,
    ):
        """A client of the existing scheduler at ``address`` (or in ``scheduler_file``, see
        :func:`scheduler_address`).  ``InputError`` for an address of the wrong form
        (:func:`check_address`), where no scheduler answers there within ``timeout``
        seconds, handshake included, or what answers is not one (:func:`probe_scheduler`);
        ``timeout`` also bounds the wait for a scheduler lost later."""
        from distributed import Client

        if scheduler_file:
            address = scheduler_address(scheduler_file)
        where = f"{address}" + (f" (from {scheduler_file})" if scheduler_file else "")
        check_address(address, f"the address in {scheduler_file}" if scheduler_file else "--scheduler")
        probe_scheduler(address, where, timeout)  # the handshake bounded too, and what answers checked
        try:
            client = Client(address, timeout=f"{timeout}s")
        except (OSError, ValueError, TypeError) as exc:  # TimeoutError is an OSError
            why = " ".join(f"{type(exc).__name__}: {exc}".split())
            raise InputError(
                f"no Dask scheduler answered at {where} within {timeout:g} s (--connect-timeout): {why}"
            ) from None
        n = len(client.scheduler_info(n_workers=-1).get("workers", {}))
        return cls(client, f"Dask scheduler {client.scheduler.address} ({n} workers now)", None, retries)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        # Ctrl-C, SIGTERM (safeio.Terminated): without the warnings of the cases cut short
        self.close(quiet=exc_type is not None and not issubclass(exc_type, Exception))
        return False

    def close(self, quiet: bool = False):
        """Close the client (and the local cluster); ``quiet``: without the warnings of
        the cases cut short."""
        if quiet and self.cluster is not None:
            _quiet()
            with contextlib.suppress(Exception):
                self.client.run(_quiet)
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()

    def _running(self, keys) -> int:
        try:
            processing = self.client.processing()
        except Exception:
            return 0
        return sum(k in keys for ks in processing.values() for k in ks)

    def run(
        self, fn: Callable[[dict], dict], todo: Iterable[tuple[str, dict]], status: Callable[[int], None] | None = None
    ) -> Iterator[tuple[str, dict | BaseException]]:
        """Yield (case id, record) as cases finish; a case whose task failed (its workers
        died ``retries`` + 1 times, or it raised) yields (case id, the exception)."""
        from distributed import as_completed

        futures = {}
        for cid, case in todo:
            # the key is the case id: two clients of one scheduler share the task; one
            # task group for all cases, so that Dask queues them on the scheduler
            futures[self.client.submit(fn, case, key=("sweep-case", cid), retries=self.retries)] = cid
        keys = {f.key for f in futures}
        done = as_completed(futures)
        try:
            while not done.is_empty():
                for fut in done.next_batch(block=False):
                    cid = futures[fut]
                    keys.discard(fut.key)
                    if fut.status == "finished":
                        yield cid, fut.result()
                    elif fut.status == "error":
                        yield cid, fut.exception()
                    else:
                        raise EngineError(f"case {cid} was {fut.status} on the cluster (scheduler lost?)")
                    fut.release()
                if status:
                    status(self._running(keys))
                time.sleep(self.poll_s)
        finally:
            futures.clear()  # releases the cases not run: the scheduler forgets them
