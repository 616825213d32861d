"""A fingerprint of what code computes, blind to comments, docstrings, layout and names
that compute nothing.

Sweep records are keyed by the code that made them; hashing the source bytes would
invalidate every record on a comment or docstring edit, and hashing names would
invalidate them on a module move or a local rename.  This hashes the compiled bytecode
instead: instructions, constants (docstrings left out), the global and attribute names
the code reads (``co_names``: which function a formula calls is part of what it
computes) and the values of module-level constants, recursively through nested code
objects, with no line numbers.

Left out, because they change no result: module names (a module may move), the
qualified names of functions and classes, local-variable and closure-variable names
(``LOAD_FAST`` addresses locals by index), and the order of the modules and of the
objects in them (each top-level object is hashed alone; the fingerprint is over the
sorted object digests, each over everything the object reaches, so a function moved to
another fingerprinted module keeps it).
A top-level object's own name is kept: callers reach it by that name.
"""

from __future__ import annotations

import hashlib
import types


def _canon(c) -> str:
    """repr with sets in sorted order (a frozenset's order follows the string hash seed,
    which differs from process to process)."""
    if isinstance(c, (frozenset, set)):
        return "{" + ",".join(sorted(_canon(x) for x in c)) + "}"
    if isinstance(c, tuple):
        return "(" + ",".join(_canon(x) for x in c) + ")"
    return repr(c)


def _code(co: types.CodeType, out) -> None:
    out.update(co.co_code)
    for i, c in enumerate(co.co_consts):
        if isinstance(c, types.CodeType):
            _code(c, out)
        elif i == 0 and isinstance(c, str) and _has_docstring(co):
            continue  # the docstring
        else:
            out.update(_canon(c).encode())
    out.update(
        repr(
            (
                co.co_names,
                co.co_argcount,
                co.co_posonlyargcount,
                co.co_kwonlyargcount,
                co.co_nlocals,
                len(co.co_freevars),
                co.co_flags,
            )
        ).encode()
    )


def _has_docstring(co: types.CodeType) -> bool:
    # Python 3.11: a function's docstring is co_consts[0] when its body starts with one;
    # the same string as a first constant otherwise is rare, and at worst ignored
    return bool(co.co_consts) and isinstance(co.co_consts[0], str)


def _value(v, out, seen) -> None:
    if isinstance(v, types.FunctionType):
        if id(v) in seen:
            return
        seen.add(id(v))
        out.update(b"function")
        _code(v.__code__, out)
        for d in v.__defaults__ or ():
            _value(d, out, seen)
    elif isinstance(v, type):
        if id(v) in seen:
            return
        seen.add(id(v))
        out.update(b"class")
        for name in sorted(vars(v)):
            if not name.startswith("__"):
                out.update(name.encode())
                _value(vars(v)[name], out, seen)
    elif isinstance(v, (list, tuple)):
        out.update(f"{type(v).__name__}{len(v)}".encode())
        for x in v:
            _value(x, out, seen)
    elif isinstance(v, (int, float, str, bytes, bool, frozenset, set, type(None))):
        out.update(_canon(v).encode())
    elif isinstance(v, dict):
        for k in sorted(v, key=repr):
            out.update(repr(k).encode())
            _value(v[k], out, seen)
    elif hasattr(v, "__dataclass_fields__"):  # e.g. the registry's Option entries
        for name in v.__dataclass_fields__:
            out.update(name.encode())
            _value(getattr(v, name), out, seen)
    else:  # other objects (compiled kernels, modules' handles): their type only, never an id
        out.update(type(v).__name__.encode())


def _defined_here(v, mod) -> bool:
    """False for a function or class imported from another module (fingerprinted
    there)."""
    if isinstance(v, (types.FunctionType, type)):
        return getattr(v, "__module__", mod.__name__) in (mod.__name__, None)
    return True


def modules_fingerprint(modules) -> str:
    """12 hex digits over every function, class and constant defined in ``modules``,
    independent of the modules' names and order."""
    digests = set()  # a constant re-exported by a second module counts once
    for mod in modules:
        for name, v in vars(mod).items():
            if name.startswith("__") or isinstance(v, types.ModuleType) or not _defined_here(v, mod):
                continue
            one = hashlib.sha1(name.encode() + b"\0")
            _value(v, one, set())  # each object whole: what it reaches, wherever defined
            digests.add(one.hexdigest())
    return hashlib.sha1("".join(sorted(digests)).encode()).hexdigest()[:12]
