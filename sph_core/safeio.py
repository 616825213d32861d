"""Checks before work and writes that never leave half a result.

Shared by every entry point (``sphbench``, ``python -m analysis.report``, the asv
setup): the limits a run must fit (index widths, a memory estimate against the
RAM available), and atomic writes of files and whole folders.

Temporary files and folders are hidden and never match the output's glob
(``.final.npz.tmp-1a2b3c4d`` next to ``final.npz``); outputs are created with the
usual mode (0666 or 0777 less the umask), and an existing output is replaced only
once the new one is complete.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import shutil
import signal
import stat
import sys

# 32-bit particle, key and cell indices (the Taichi drivers' ti.i32 fields)
INT32_MAX = 2**31 - 1
# 64-bit indices (the Numba drivers' np.int64 arrays)
INT64_MAX = 2**63 - 1
# Memory of a run, conservatively: per particle (every driver's state, grid and
# neighbour arrays, with room for a neighbour list that grows), per hash-table slot,
# and a fixed runtime share (Numba/LLVM or Taichi).
BYTES_PER_PARTICLE = 600
BYTES_PER_SLOT = 24
BYTES_RUNTIME = 512 * 2**20


class CheckFailed(ValueError):
    """A run or an output that cannot work, said in one line."""


def _gib(n: float) -> str:
    return f"{n / 2**30:.3g} GiB" if n >= 2**30 else f"{n / 2**20:.3g} MiB"


def grid_cells(scene) -> int:
    """Cells of the container's grid (``grid.grid_layout``): the range of a cell id."""
    from sph_core.sim.grid import grid_layout

    *_, nx, ny, nz = grid_layout(scene.box_min, scene.box_max, scene.h)
    return nx * ny * nz


def wall_count(scene) -> int:
    """The fixed wall particles a driver appends for ``scene`` (0 unless its boundary is
    made of particles): :func:`sph_core.sim.walls.count`."""
    from sph_core.sim import walls

    return walls.count(scene)


def memory_estimate(scene, frames: int = 0, samples: int = 0) -> int:
    """Bytes a run of ``scene`` needs: driver arrays (fluid and wall particles), hash
    table, runtime, plus ``frames`` saved states (x, v, rho, p) and ``samples`` per-step
    timings."""
    item = 4 if scene.precision == "f32" else 8
    n_all = scene.n + wall_count(scene)
    return (
        n_all * BYTES_PER_PARTICLE
        + scene.table_size * BYTES_PER_SLOT
        + BYTES_RUNTIME
        + frames * n_all * 8 * item
        + samples * 32
    )


def available_memory() -> int:
    import psutil

    return int(psutil.virtual_memory().available)


def _count(n: int) -> str:
    """A count in three significant digits, however large (a float cannot hold every int)."""
    try:
        return f"{n:.3g}"
    except OverflowError:
        return f"about 1e{len(str(n)) - 1}"


def check_run(scene, taichi: bool, frames: int = 0, samples: int = 0, what: str = "", what_grid: str = "") -> None:
    """Raise :class:`CheckFailed` if a run of ``scene`` cannot work here: indices that
    overflow the drivers' integer types, or more memory than is available.

    ``what`` names the input at fault in the message (e.g. ``"--n 100000000000"``);
    ``what_grid`` the one at fault when the container has too many grid cells (default
    ``what``).
    """
    what = what or f"n={scene.n}"
    width, kind = (INT32_MAX, "32-bit (Taichi drivers)") if taichi else (INT64_MAX, "64-bit")
    if scene.n > INT32_MAX:
        raise CheckFailed(f"{what}: {scene.n} particles, more than {INT32_MAX}")
    if scene.table_size > width:
        raise CheckFailed(f"{what}: hash table of {scene.table_size} slots overflows {kind} indices")
    cells = grid_cells(scene)
    if cells > width:
        raise CheckFailed(
            f"{what_grid or what}: the container has {_count(cells)} grid cells (box / h per axis), "
            f"more than {kind} cell indices hold ({width})"
        )
    need, have = memory_estimate(scene, frames, samples), available_memory()
    if need > have:
        extra = (f", {frames:.4g} saved frames" if frames else "") + (
            f", {samples:.4g} timing samples" if samples else ""
        )
        walls = wall_count(scene)
        who = f"{scene.n} particles" if not walls else f"{scene.n} fluid and {walls} wall particles"
        raise CheckFailed(
            f"{what}: needs about {_gib(need)} of memory (estimate for {who}{extra}), {_gib(have)} available"
        )


class Terminated(BaseException):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt so that every ``finally`` and
    atomic write cleans up (see :func:`sigterm_raises`)."""


@contextlib.contextmanager
def sigterm_raises():
    """Within the block, SIGTERM raises :class:`Terminated` (the main thread only)."""

    def handler(signum, frame):
        raise Terminated()

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: keep the default
        previous = None
    try:
        yield
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


# ------------------------------------------------------------------ writing
def _hidden_name(folder: str, name: str) -> str:
    """A hidden, unused name next to ``name`` that no ``*.<ext>`` glob matches."""
    limit = 255
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        pass
    stem = name[: max(1, limit - len(".tmp-12345678") - 1)]
    return os.path.join(folder, f".{stem}.tmp-{secrets.token_hex(4)}")


def show(path) -> str:
    """A path in one printable line: control characters and bytes that are not UTF-8
    (a name may hold any byte but / and NUL) escaped, a path longer than 300 characters
    shortened in the middle."""
    text = os.fsdecode(path) if isinstance(path, bytes) else str(path)
    text = "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)
    return text if len(text) <= 300 else f"{text[:160]}...{text[-120:]} ({len(text)} characters)"


def printable_streams() -> None:
    """stdout and stderr write any path: a character the terminal's encoding cannot take
    (a file name's bytes that are not UTF-8, under a strict UTF-8 locale) is escaped
    instead of failing the print, and so the command, after its work is done."""
    for stream in (sys.stdout, sys.stderr):
        if getattr(stream, "errors", None) == "strict" and hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")


def folder_problem(folder) -> str | None:
    """Why ``folder`` cannot be used as a folder, in words that are true of it (a folder
    that exists is never said not to); None where it is a folder."""
    try:
        st = os.stat(folder)
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            parts = os.fsencode(folder).split(b"/")
            longest = max(parts, key=len)
            try:
                limit = os.pathconf(os.path.dirname(os.path.abspath(folder)) or "/", "PC_NAME_MAX")
            except (OSError, ValueError):
                limit = 255
            if len(longest) > limit:
                return f"has a name too long: a part of it is {len(longest)} bytes, the limit is {limit}"
            return f"has a name too long: the path is {len(os.fsencode(folder))} bytes, more than the system takes"
        if exc.errno == errno.ENOENT:
            return "does not exist"
        if exc.errno == errno.ENOTDIR:
            return "does not exist (a part of its path is a file)"
        return f"cannot be reached ({exc.strerror or exc})"
    if not stat.S_ISDIR(st.st_mode):
        return "is a file, not a folder"
    return None


def check_output_file(path: str, suffix: str = "", option: str = "--out") -> str:
    """The absolute path of a file output that can be written, else :class:`CheckFailed`.

    Checks, before any work: the suffix, that the folder exists and is writable, that
    the name is not too long and not a folder, by creating (and removing) the hidden
    temporary file the write will use.
    """
    path = os.path.abspath(path)
    if suffix and not path.endswith(suffix):
        raise CheckFailed(f"{option} must end in {suffix}, got {show(path)}")
    folder, name = os.path.split(path)
    problem = folder_problem(folder)
    if problem:
        raise CheckFailed(f"{option} folder {problem}: {show(folder)}")
    if os.path.isdir(path):
        raise CheckFailed(f"{option} is a directory: {show(path)}")
    if not os.access(folder, os.W_OK):
        raise CheckFailed(f"{option} folder is not writable: {show(folder)}")
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if len(os.fsencode(name)) > limit:
        raise CheckFailed(f"{option} file name is longer than {limit} bytes: {show(name[:40])}...")
    probe = _hidden_name(folder, name)
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        os.unlink(probe)
    except OSError as exc:
        raise CheckFailed(f"{option}: cannot write in {show(folder)}: {exc.strerror}") from None
    return path


def describe(exc: OSError, path: str) -> str:
    """One line for a failed write: the file and the reason."""
    reason = exc.strerror or str(exc)
    if exc.errno == errno.EFBIG:
        reason += " (file size limit)"
    return f"cannot write {show(path)}: {reason}"


@contextlib.contextmanager
def atomic_file(path: str, mode: str = "wb"):
    """Write ``path`` through a hidden temporary file in its folder, renamed over
    ``path`` only when the block ends without an error (the old file is kept
    otherwise, and the temporary file removed).  The file gets the usual mode."""
    folder, name = os.path.split(os.path.abspath(path))
    while True:
        tmp = _hidden_name(folder, name)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def check_output_folder(path: str, marker: str, marker_start: str = "", option: str = "--out", written=None) -> str:
    """The absolute path of a folder output that :func:`atomic_folder` can replace.

    An existing folder must be empty or hold ``marker`` (a file this tool wrote,
    beginning with ``marker_start``), so that a mistyped ``--out`` never replaces a
    folder of someone else's files; and, with ``written`` (``written(folder)``: the names
    of the entries this tool wrote there, read from its own record of them), nothing
    besides the marker and those entries, since replacing the folder would delete them.
    A symbolic link is followed (the folder it points to is replaced, the link kept).
    """
    path = os.path.realpath(path)
    parent = os.path.dirname(path)
    if os.path.exists(path) and not os.path.isdir(path):
        raise CheckFailed(f"{option} is a file, not a folder: {show(path)}")
    problem = folder_problem(parent)
    if problem:
        raise CheckFailed(f"{option}: the folder it goes in {problem}: {show(parent)}")
    if not os.access(parent, os.W_OK):
        raise CheckFailed(f"{option}: the folder it goes in is not writable: {show(parent)}")
    if len(os.fsencode(os.path.basename(path))) > _name_max(parent):
        raise CheckFailed(
            f"{option} has a name too long (over {_name_max(parent)} bytes): {show(os.path.basename(path)[:40])}..."
        )
    entries = sorted(os.listdir(path)) if os.path.isdir(path) else []
    if entries and not _starts_with(os.path.join(path, marker), marker_start):
        raise CheckFailed(
            f"{option} {show(path)} holds files but no {marker} of this tool: not a folder "
            "it wrote, so it is not replaced; give a new or empty folder"
        )
    if entries and written is not None:
        ours = {marker, *written(path)}
        foreign = [n for n in entries if n not in ours or not os.path.isfile(os.path.join(path, n))]
        if foreign:
            shown = ", ".join(show(n) for n in foreign[:3]) + (", ..." if len(foreign) > 3 else "")
            raise CheckFailed(
                f"{option} {show(path)} holds {len(foreign)} entr{'y' if len(foreign) == 1 else 'ies'} this tool "
                f"did not write ({shown}): replacing the folder would delete them; move them out or give another folder"
            )
    if os.path.isdir(path) and os.path.ismount(path):
        raise CheckFailed(f"{option} {show(path)} is a mount point: it cannot be replaced whole; give a folder in it")
    return path


def _name_max(folder: str) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _starts_with(path: str, text: str) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(len(text.encode())) == text.encode()
    except OSError:
        return False


class FolderSwap:
    """A folder replaced whole: built in a hidden temporary sibling (:attr:`tmp`), the old
    folder moved aside (:meth:`set_aside`, where a folder that cannot be moved, a mount
    point or an immutable one, fails while nothing else is written), the new one renamed
    in (:meth:`commit`) and the old one removed; :meth:`abort` puts everything back."""

    def __init__(self, path: str):
        self.path = os.path.abspath(path)
        self.parent, self.name = os.path.split(self.path)
        self.old = None
        while True:
            self.tmp = _hidden_name(self.parent, self.name)
            try:
                os.mkdir(self.tmp, 0o777)
                break
            except FileExistsError:
                continue
            except OSError as exc:
                raise CheckFailed(f"cannot create a folder in {show(self.parent)}: {exc.strerror}") from None

    def set_aside(self) -> None:
        """Move the old folder (if any) to a hidden name; an ``OSError`` leaves it as it was."""
        if self.old is None and os.path.isdir(self.path):
            old = _hidden_name(self.parent, self.name + ".old")
            os.rename(self.path, old)
            self.old = old

    def commit(self) -> None:
        self.set_aside()
        os.rename(self.tmp, self.path)
        if self.old is not None:
            shutil.rmtree(self.old, ignore_errors=True)
            self.old = None

    def abort(self) -> None:
        if self.old is not None and not os.path.exists(self.path):
            os.rename(self.old, self.path)  # put the previous folder back
        self.old = None
        shutil.rmtree(self.tmp, ignore_errors=True)


@contextlib.contextmanager
def atomic_folder(path: str):
    """Build a folder in a hidden temporary sibling (yielded) and swap it in whole for
    ``path`` when the block ends without an error (:class:`FolderSwap`); on an error, or
    an interrupt, the temporary folder is removed and ``path`` is left as it was."""
    swap = FolderSwap(path)
    try:
        yield swap.tmp
        swap.commit()
    except BaseException:
        swap.abort()
        raise
