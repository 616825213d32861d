"""A run as a ParaView time series: ``DIR/run.pvd`` and one ``.vtu`` file per saved frame.

Written through pyevtk (``pointsToVTK`` for each frame: an unstructured grid of vertices,
binary appended data; ``VtkGroup`` for the collection).  Each frame holds the particles'
positions and the point data ``velocity`` (3 components), ``density``, ``pressure`` and
``kind`` (0 fluid, 1 wall particle), in the run's precision, and the field ``TimeValue``
(its simulated time, s).  The ``.pvd`` names every frame by its simulated time, so
ParaView's time slider shows seconds.

The folder is written like every other output (:mod:`sph_core.safeio`): built in a hidden
temporary sibling and swapped in whole, so an error or an interrupt leaves the old folder
(or none); an existing folder is replaced only if it is empty or holds a ``run.pvd`` this
module wrote (it begins with :data:`MARKER`).

:func:`read_pvd` and :func:`read_vtu` read such a series back (no VTK needed): the
frames' times and files, and a frame's points and arrays.
"""

from __future__ import annotations

import contextlib
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable

import numpy as np

from sph_core import safeio

PVD = "run.pvd"
MARKER = '<?xml version="1.0"?>\n<!-- sphbench run'
KIND_FLUID, KIND_WALL = 0, 1


def check_folder(path: str, option: str = "--vtk") -> str:
    """The absolute path of a series folder that can be written, else
    :class:`~sph_core.safeio.CheckFailed` (one line): see :func:`safeio.check_output_folder`;
    an earlier series' folder is replaced only if it holds nothing but its ``run.pvd`` and
    the frames that names (:func:`written`)."""
    return safeio.check_output_folder(path, PVD, marker_start=MARKER, option=option, written=written)


def written(folder: str) -> set:
    """The names of the frame files the ``run.pvd`` in ``folder`` names (none where it
    cannot be read): the files an earlier series wrote there."""
    try:
        return {os.path.basename(f) for _, f in read_pvd(os.path.join(folder, PVD))}
    except (OSError, ValueError, TypeError, ET.ParseError):
        return set()


def frame_name(i: int, count: int) -> str:
    """``frame_0000.vtu``, ...: zero-padded so the names sort in time order."""
    return f"frame_{i:0{max(4, len(str(count - 1)))}d}.vtu"


def _column(a: np.ndarray, j: int) -> np.ndarray:
    return np.ascontiguousarray(a[:, j])


def write_frame(path: str, t: float, x, v, rho, p, kind=None) -> None:
    """One frame at ``path`` (ending in .vtu): positions ``x`` (N, 3), point data
    ``velocity`` ``v`` (N, 3), ``density`` ``rho``, ``pressure`` ``p`` (N,) and ``kind``
    (N,; default all fluid), field ``TimeValue`` = ``t``."""
    from pyevtk.hl import pointsToVTK

    if not path.endswith(".vtu"):
        raise ValueError(f"a frame's file must end in .vtu, got {path!r}")
    x, v = np.asarray(x), np.asarray(v)
    n = len(x)
    rho, p = np.ascontiguousarray(rho), np.ascontiguousarray(p)
    kind = np.full(n, KIND_FLUID, np.uint8) if kind is None else np.ascontiguousarray(kind, dtype=np.uint8)
    if x.shape != (n, 3) or v.shape != (n, 3) or rho.shape != (n,) or p.shape != (n,) or kind.shape != (n,):
        raise ValueError(
            f"a frame needs x, v of shape (N, 3) and rho, p, kind of shape (N,), got "
            f"{x.shape}, {v.shape}, {rho.shape}, {p.shape}, {kind.shape}"
        )
    data = {
        "velocity": (_column(v, 0), _column(v, 1), _column(v, 2)),
        "density": rho,
        "pressure": p,
        "kind": kind,
    }
    pointsToVTK(
        path[: -len(".vtu")],
        _column(x, 0),
        _column(x, 1),
        _column(x, 2),
        data=data,
        fieldData={"TimeValue": np.array([float(t)])},
    )


def write_frames(folder: str, frames: Iterable, note: str = "") -> list[str]:
    """Every frame of ``frames`` ((t, x, v, rho, p, kind) each; kind may be None) into
    ``folder``, and ``folder/run.pvd`` naming them with their times; returns the frame
    files' names.  ``note``: one line for the .pvd's comment (the scene, the driver)."""
    from pyevtk.vtk import VtkGroup

    frames = list(frames)
    names = []
    group = VtkGroup(os.path.join(folder, PVD[: -len(".pvd")]))
    for i, (t, x, v, rho, p, kind) in enumerate(frames):
        name = frame_name(i, len(frames))
        write_frame(os.path.join(folder, name), t, x, v, rho, p, kind)
        group.addFile(os.path.join(folder, name), sim_time=float(t))
        names.append(name)
    group.save()
    # mark the collection as this tool's (safeio.check_output_folder reads the marker)
    pvd = os.path.join(folder, PVD)
    with open(pvd, encoding="utf-8") as f:
        text = f.read()
    head = '<?xml version="1.0"?>'
    if not text.startswith(head):
        raise RuntimeError(f"pyevtk wrote an unexpected collection header: {text[:40]!r}")
    comment = " ".join(f"sphbench run: {len(frames)} frames; {note}".split()).replace("--", "- -")
    with open(pvd, "w", encoding="utf-8") as f:
        f.write(f"{head}\n<!-- {comment} -->{text[len(head) :]}")
    return names


@contextlib.contextmanager
def series_folder(path: str, frames: Iterable, note: str = ""):
    """Write the series into a hidden temporary sibling of ``path``, move the old folder
    aside, and swap the new one in for ``path`` when the block ends without an error;
    whatever the block writes besides (the run's .npz) comes after the old folder was
    moved, so a folder that cannot be replaced (a mount point, an immutable folder) fails
    before it, and on an error or an interrupt nothing of the series stays and the old
    folder is back."""
    swap = safeio.FolderSwap(path)
    try:
        write_frames(swap.tmp, frames, note)
        swap.set_aside()
        yield swap.tmp
        swap.commit()
    except BaseException:
        swap.abort()
        raise


# ------------------------------------------------------------------ reading back
def read_pvd(path: str) -> list[tuple[float, str]]:
    """(time, file path) of every frame a .pvd names, in its order."""
    root = ET.parse(path).getroot()
    folder = os.path.dirname(os.path.abspath(path))
    return [(float(d.get("timestep")), os.path.join(folder, d.get("file"))) for d in root.iter("DataSet")]


_VTK_TYPES = {
    "Int8": "i1",
    "UInt8": "u1",
    "Int16": "i2",
    "UInt16": "u2",
    "Int32": "i4",
    "UInt32": "u4",
    "Int64": "i8",
    "UInt64": "u8",
    "Float32": "f4",
    "Float64": "f8",
}


def read_vtu(path: str) -> dict:
    """The arrays of a .vtu file with raw appended data (as pyevtk writes it): name ->
    array, with ``points`` (N, 3), vectors (N, 3), scalars (N,), and ``n_points``."""
    with open(path, "rb") as f:
        data = f.read()
    tag = b'<AppendedData encoding="raw">'
    at = data.find(tag)
    if at < 0:
        raise ValueError(f"{path}: no raw appended data")
    header = data[:at].decode("ascii")
    start = data.index(b"_", at + len(tag)) + 1
    attrs = dict(re.findall(r'(\w+)="([^"]*)"', re.search(r"<VTKFile([^>]*)>", header).group(1)))
    order = "<" if attrs.get("byte_order", "LittleEndian") == "LittleEndian" else ">"
    size = np.dtype(order + ("u8" if attrs.get("header_type") == "UInt64" else "u4"))
    out = {"n_points": int(re.search(r'NumberOfPoints="(\d+)"', header).group(1))}
    for m in re.finditer(r"<DataArray([^>]*)>", header):
        a = dict(re.findall(r'(\w+)="([^"]*)"', m.group(1)))
        offset = start + int(a["offset"])
        nbytes = int(np.frombuffer(data, size, 1, offset)[0])
        dtype = np.dtype(order + _VTK_TYPES[a["type"]])
        arr = np.frombuffer(data, dtype, nbytes // dtype.itemsize, offset + size.itemsize).copy()
        comps = int(a.get("NumberOfComponents", "1"))
        out[a["Name"]] = arr.reshape(-1, comps) if comps > 1 else arr
    return out
