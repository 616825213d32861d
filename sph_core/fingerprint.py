"""A fingerprint of what code computes, blind to comments, docstrings and layout.

Sweep records are keyed by the code that made them; hashing the source bytes would
invalidate every record on a comment or docstring edit.  This hashes the compiled
bytecode instead: instructions, constants (docstrings left out), names and the
values of module-level constants, recursively through nested code objects, with no
line numbers.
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
    out.update(repr((co.co_names, co.co_varnames, co.co_freevars, co.co_argcount)).encode())


def _has_docstring(co: types.CodeType) -> bool:
    # Python 3.11: a function's docstring is co_consts[0] when its body starts with one;
    # the same string as a first constant otherwise is rare, and at worst ignored
    return bool(co.co_consts) and isinstance(co.co_consts[0], str)


def _value(v, out, seen) -> None:
    if isinstance(v, types.FunctionType):
        if id(v) in seen:
            return
        seen.add(id(v))
        out.update(v.__qualname__.encode())
        _code(v.__code__, out)
    elif isinstance(v, type):
        if id(v) in seen:
            return
        seen.add(id(v))
        out.update(v.__qualname__.encode())
        for name in sorted(vars(v)):
            if not name.startswith("__"):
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
            _value(getattr(v, name), out, seen)
    else:  # other objects (compiled kernels, modules' handles): their type only, never an id
        out.update(type(v).__qualname__.encode())


def modules_fingerprint(modules) -> str:
    """12 hex digits over every function, class and constant defined in ``modules``."""
    out = hashlib.sha1()
    for mod in modules:
        seen: set = set()
        out.update(mod.__name__.encode())
        for name in sorted(vars(mod)):
            v = vars(mod)[name]
            if name.startswith("__") or isinstance(v, types.ModuleType):
                continue
            if getattr(v, "__module__", mod.__name__) not in (mod.__name__, None) and \
                    isinstance(v, (types.FunctionType, type)):
                continue  # imported from elsewhere: fingerprinted there
            out.update(name.encode())
            _value(v, out, seen)
    return out.hexdigest()[:12]
