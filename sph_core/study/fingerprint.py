"""A fingerprint of what code computes, blind to comments, docstrings, layout and names
that compute nothing.

Sweep records are keyed by the code that made them; hashing the source bytes would
invalidate every record on a comment or docstring edit, and hashing names would
invalidate them on a module move or a local rename.  This hashes each function's
instruction stream instead: every instruction with its argument, constants by value
(nested code objects recursively), the global and attribute names the code reads (which
function a formula calls is part of what it computes), plus the values of module-level
constants and of the registry's entries.

Left out, because they change no result: line numbers and docstrings; module names (a
module may move), and so the module path and the relative depth of an import made
inside a function from the fingerprinted modules' own packages (what it imports, by name,
stays in; another library's module name stays in too); the qualified names of functions
and classes; local and closure variables' names (hashed by their index); and the order
of the modules and of the objects in them (each top-level object is hashed alone, over
everything it reaches, and the fingerprint is over the sorted object digests, so a
function moved to another fingerprinted module keeps it).  A top-level object's own name
is kept: callers reach it by that name.
"""

from __future__ import annotations

import dis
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


# instructions whose argument is a local or closure variable: hashed by index, not name
_BY_INDEX = frozenset(dis.haslocal) | frozenset(dis.hasfree)


def _own(module: str, level, own: tuple) -> bool:
    """Whether an import names a module of the fingerprinted packages (relative, or under
    one of ``own``): where such a module lives is not what the code computes."""
    return bool(level) or any(module == p or module.startswith(p + ".") for p in own)


def _code(co: types.CodeType, out, own: tuple = ()) -> None:
    """The instruction stream of ``co`` (and of the code objects it creates): each
    instruction's name and argument, with constants by value (a nested function's code
    recursively), global and attribute names by name, locals and closure variables by
    index, and the module path and depth of an import left out.  A docstring is not an
    instruction's argument, so it is not in; nor are line numbers."""
    ins = list(dis.get_instructions(co))
    for i, op in enumerate(ins):
        if op.opcode in _BY_INDEX:
            arg = str(op.arg)
        elif op.opname == "IMPORT_NAME" and _own(op.argval, ins[i - 2].argval if i >= 2 else 0, own):
            arg = "<module>"
        elif (
            op.opname == "LOAD_CONST"
            and i + 2 < len(ins)
            and ins[i + 2].opname == "IMPORT_NAME"
            and _own(ins[i + 2].argval, op.argval, own)
        ):
            arg = "<level>"
        elif isinstance(op.argval, types.CodeType):
            out.update(op.opname.encode())
            _code(op.argval, out, own)
            continue
        elif op.opcode in dis.hasconst:
            arg = _canon(op.argval)
        elif op.arg is None:
            arg = ""
        else:
            arg = repr(op.argval)
        out.update(f"{op.opname} {arg};".encode())
    out.update(repr((co.co_argcount, co.co_posonlyargcount, co.co_kwonlyargcount, co.co_nlocals, co.co_flags)).encode())


def _value(v, out, seen, own: tuple = ()) -> None:
    if isinstance(v, types.FunctionType):
        if id(v) in seen:
            return
        seen.add(id(v))
        out.update(b"function")
        _code(v.__code__, out, own)
        for d in v.__defaults__ or ():
            _value(d, out, seen, own)
    elif isinstance(v, type):
        if id(v) in seen:
            return
        seen.add(id(v))
        out.update(b"class")
        for name in sorted(vars(v)):
            if not name.startswith("__"):
                out.update(name.encode())
                _value(vars(v)[name], out, seen, own)
    elif isinstance(v, (list, tuple)):
        out.update(f"{type(v).__name__}{len(v)}".encode())
        for x in v:
            _value(x, out, seen, own)
    elif isinstance(v, (int, float, str, bytes, bool, frozenset, set, type(None))):
        out.update(_canon(v).encode())
    elif isinstance(v, dict):
        for k in sorted(v, key=repr):
            out.update(repr(k).encode())
            _value(v[k], out, seen, own)
    elif hasattr(v, "__dataclass_fields__"):  # e.g. the registry's Option entries
        for name in v.__dataclass_fields__:
            out.update(name.encode())
            _value(getattr(v, name), out, seen, own)
    elif isinstance(_source_function(v), types.FunctionType):
        # a decorated function (functools.cache's wrapper, a Numba intrinsic): what it
        # computes is the Python function it wraps
        out.update(type(v).__name__.encode())
        _value(_source_function(v), out, seen, own)
    else:  # other objects (modules' handles, runtime state): their type only, never an id
        out.update(type(v).__name__.encode())


def _source_function(v):
    """The Python function behind a wrapper: ``__wrapped__`` (functools' decorators),
    ``_defn`` (a Numba ``@intrinsic``) or ``py_func`` (a Numba dispatcher); None for any
    other object."""
    for attr in ("__wrapped__", "_defn", "py_func"):
        f = getattr(v, attr, None)
        if isinstance(f, types.FunctionType):
            return f
    return None


def _defined_here(v, mod) -> bool:
    """False for a function or class imported from another module (fingerprinted
    there)."""
    if isinstance(v, (types.FunctionType, type)):
        return getattr(v, "__module__", mod.__name__) in (mod.__name__, None)
    return True


def modules_fingerprint(modules) -> str:
    """12 hex digits over every function, class and constant defined in ``modules``,
    independent of the modules' names and order."""
    modules = list(modules)
    own = tuple(sorted({m.__name__.split(".")[0] for m in modules}))  # their packages
    digests = set()  # a constant re-exported by a second module counts once
    for mod in modules:
        for name, v in vars(mod).items():
            if name.startswith("__") or isinstance(v, types.ModuleType) or not _defined_here(v, mod):
                continue
            one = hashlib.sha1(name.encode() + b"\0")
            _value(v, one, set(), own)  # each object whole: what it reaches, wherever defined
            digests.add(one.hexdigest())
    return hashlib.sha1("".join(sorted(digests)).encode()).hexdigest()[:12]
