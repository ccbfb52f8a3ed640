"""A declaration's content: the one definition the registry, the compile caches and resume use.

Two declarations (plants, laws, kinematic designs, nominals, model forms) with the same
content are the same declaration: a notebook cell that declares one re-runs, and every
cache key that names a declaration holds its content, so an edited one never reuses what
the old one computed. Content is what cloudpickle's by-value pickling captures of the
declaration's functions, plus its plain fields (name, states, defaults, units, each
:class:`~fpijax.Param`):

- a function's code (bytecode, constants, names; nested functions' code too), its default
  arguments, its closure's values, and every module global its code reads, each taken the
  same way: a helper function by value, a constant by value, a module by its name;
- functions, classes and objects of libraries (the standard library, installed packages
  other than the declaration's own, fpijax, JAX, NumPy) by reference where they are
  importable: their module and qualified name, so that fpijax's or JAX's own code is the
  fpijax and JAX version, not a walk through them (a shipped declaration's content is its
  fields and the names of its functions); a declaration's own package is always taken by
  value, installed or not.

Left out on purpose: file names and line numbers (moving a plug-in file or adding a line
above a function leaves its content as it was) and docstrings of functions.

The hash is computed when asked, from the objects as they are then: a module global that a
declaration reads and that is changed afterwards changes its content. JAX traced the old
value into the programs this process already compiled, so :func:`check_unchanged` tells
(fpijax's computing calls call it) and drops them. This module imports no JAX.
"""

from __future__ import annotations

import dataclasses
import dis
import functools
import hashlib
import struct
import sys
import sysconfig
import types
import warnings
from pathlib import Path

# Packages always taken by reference (their version stands for their code).
_LIBRARIES = ("fpijax", "jax", "jaxlib", "numpy", "scipy", "optax", "equinox")
_LIBRARY_DIRS = tuple(
    str(Path(p).resolve())
    for p in {sysconfig.get_paths()[k] for k in ("stdlib", "platstdlib", "purelib", "platlib")}
)
# Code-object fields that say what the code does (not where it is written).
_CODE_FIELDS = ("co_argcount", "co_posonlyargcount", "co_kwonlyargcount", "co_flags",
                "co_code", "co_names", "co_varnames", "co_freevars", "co_cellvars", "co_name")


def _top(module: str | None) -> str:
    return (module or "").split(".")[0]


def _library_module(module: str | None, own: frozenset) -> bool:
    """Whether objects of ``module`` are taken by reference."""
    top = _top(module)
    if not module or module == "__main__" or top in own:
        return False
    if top in _LIBRARIES or top in sys.builtin_module_names or top in sys.stdlib_module_names:
        return True
    mod = sys.modules.get(module)
    path = getattr(mod, "__file__", None)
    if not path:
        return False
    resolved = str(Path(path).resolve())
    return any(resolved.startswith(d + "/") for d in _LIBRARY_DIRS)


def _importable(obj) -> bool:
    """Whether ``obj`` is what ``module.qualname`` names (cloudpickle's by-reference test)."""
    module = sys.modules.get(getattr(obj, "__module__", None) or "")
    found = module
    for part in (getattr(obj, "__qualname__", None) or "<").split("."):
        if part.startswith("<"):
            return False
        found = getattr(found, part, None)
    return found is obj


class _Hasher:
    """A stream of typed, length-prefixed tokens into a sha256, walking an object graph."""

    def __init__(self, own: frozenset):
        self.h = hashlib.sha256()
        self.own = own
        self.seen: dict[int, int] = {}
        self.alive: list = []  # keeps walked objects alive, so their ids stay unique

    def token(self, tag: str, data: bytes = b"") -> None:
        self.h.update(tag.encode() + struct.pack("<Q", len(data)) + data)

    def text(self, tag: str, value: str = "") -> None:
        self.token(tag, value.encode("utf-8", "surrogatepass"))

    def walk(self, obj) -> None:
        if obj is None or isinstance(obj, (bool, int, float, complex, str, bytes)):
            self.text(type(obj).__name__, repr(obj))
            return
        if id(obj) in self.seen:  # a cycle or a shared object: its first place
            self.text("ref", str(self.seen[id(obj)]))
            return
        self.seen[id(obj)] = len(self.seen)
        self.alive.append(obj)
        self._walk_new(obj)

    def _walk_new(self, obj) -> None:  # noqa: C901 (one branch per kind of object)
        if isinstance(obj, (tuple, list, set, frozenset)):
            items = sorted(obj, key=repr) if isinstance(obj, (set, frozenset)) else obj
            self.text(type(obj).__name__, str(len(items)))
            for item in items:
                self.walk(item)
        elif isinstance(obj, (dict, types.MappingProxyType)):
            self.text("dict", str(len(obj)))
            for key in sorted(obj, key=repr):
                self.walk(key)
                self.walk(obj[key])
        elif isinstance(obj, types.ModuleType):
            self.text("module", obj.__name__)
        elif isinstance(obj, types.CodeType):
            self._code(obj)
        elif isinstance(obj, types.FunctionType):
            self._function(obj)
        elif isinstance(obj, type):
            self._class(obj)
        elif isinstance(obj, types.MethodType):
            self.text("method")
            self.walk(obj.__func__)
            self.walk(obj.__self__)
        elif isinstance(obj, (types.BuiltinFunctionType, types.WrapperDescriptorType,
                              types.MethodDescriptorType)):
            self.text("builtin", f"{getattr(obj, '__module__', '')}.{obj.__qualname__}")
        elif hasattr(type(obj), "__array__") and hasattr(type(obj), "shape"):
            import numpy as np

            array = np.asarray(obj)
            self.text("array", f"{array.dtype.str} {array.shape}")
            self.token("data", np.ascontiguousarray(array).tobytes())
        elif isinstance(obj, types.CellType):
            try:
                self.walk(obj.cell_contents)
            except ValueError:  # an empty cell
                self.text("empty-cell")
        else:
            self._instance(obj)

    def _code(self, code: types.CodeType) -> None:
        self.text("code", "")
        for name in _CODE_FIELDS:
            value = getattr(code, name)
            self.token(name, value if isinstance(value, bytes) else repr(value).encode())
        # Constants: a function's docstring (its first constant) is no content.
        consts = code.co_consts
        if consts and isinstance(consts[0], str) and _has_doc(code):
            consts = consts[1:]
        self.walk(tuple(consts))

    def _function(self, fn: types.FunctionType) -> None:
        if _library_module(fn.__module__, self.own) and _importable(fn):
            self.text("function-ref", f"{fn.__module__}.{fn.__qualname__}")
            return
        self.text("function", fn.__qualname__)
        self.walk(fn.__code__)
        self.walk(fn.__defaults__)
        self.walk(fn.__kwdefaults__)
        self.walk(tuple(fn.__closure__ or ()))
        glob = fn.__globals__
        names = sorted(n for n in _global_names(fn.__code__) if n in glob)
        self.walk({n: glob[n] for n in names})
        self.walk({k: v for k, v in vars(fn).items() if not k.startswith("__")})

    def _class(self, cls: type) -> None:
        if _library_module(cls.__module__, self.own) and _importable(cls):
            self.text("class-ref", f"{cls.__module__}.{cls.__qualname__}")
            return
        if cls.__module__ == "builtins":
            self.text("class-ref", cls.__qualname__)
            return
        self.text("class", cls.__qualname__)
        self.walk(cls.__bases__)
        skip = {"__dict__", "__weakref__", "__module__", "__doc__", "__qualname__",
                "__annotations__", "__match_args__", "__slots__", "_field_defaults"}
        self.walk({k: v for k, v in vars(cls).items()
                   if k not in skip and not isinstance(v, types.GetSetDescriptorType)
                   and not (isinstance(v, property) and v.fget is None)})
        self.walk(getattr(cls, "_field_defaults", None))

    def _instance(self, obj) -> None:
        # A proxy (a class with __getattr__, as fpijax's lazy jnp) answers any attribute:
        # asking it would import what it stands for.
        proxy = hasattr(type(obj), "__getattr__")
        module = None if proxy else getattr(obj, "__module__", None)
        if isinstance(module, str) and _library_module(module, self.own) and _importable(obj):
            self.text("object-ref", f"{module}.{obj.__qualname__}")  # a jitted library function
            return
        self.text("instance")
        self.walk(type(obj))
        if isinstance(obj, functools.partial):
            self.walk((obj.func, obj.args, obj.keywords))
        elif dataclasses.is_dataclass(obj):
            self.walk({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)})
        elif isinstance(obj, tuple):  # a NamedTuple
            self.walk(tuple(obj))
        elif hasattr(obj, "__dict__") or hasattr(obj, "__slots__"):
            state = dict(getattr(obj, "__dict__", {}))
            for slot in getattr(type(obj), "__slots__", ()):
                if hasattr(obj, slot):
                    state[slot] = getattr(obj, slot)
            self.walk(state)
        else:
            try:
                reduced = obj.__reduce_ex__(4)
            except Exception:  # no state to take: its type stands for it
                return
            self.walk(reduced[1:] if isinstance(reduced, tuple) else reduced)


def _has_doc(code: types.CodeType) -> bool:
    # CPython stores a function's docstring as its first constant; 3.11 has no flag for it,
    # so a leading string constant of a function (not a module or class body) counts.
    return code.co_name not in ("<module>", "<lambda>") and not code.co_name.startswith("<")


_GLOBAL_OPS = frozenset(("LOAD_GLOBAL", "STORE_GLOBAL", "DELETE_GLOBAL", "LOAD_NAME"))


@functools.lru_cache(maxsize=4096)
def _global_names(code: types.CodeType) -> frozenset[str]:
    """The global names a code object and its nested code objects read, from the bytecode
    (as cloudpickle's ``_extract_code_globals``): not an attribute name (``p.m``) that a
    global happens to share."""
    names = {i.argval for i in dis.get_instructions(code) if i.opname in _GLOBAL_OPS}
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _global_names(const)
    return frozenset(names)


def _own_packages(decl) -> frozenset:
    """The top-level packages of the functions a declaration holds (taken by value)."""
    tops = set()
    for value in _fields(decl).values():
        for fn in value if isinstance(value, tuple) else (value,):
            module = getattr(fn, "__module__", None)
            if callable(fn) and module and _top(module) not in _LIBRARIES:
                tops.add(_top(module))
    return frozenset(tops)


def _fields(decl) -> dict:
    if dataclasses.is_dataclass(decl):
        return {f.name: getattr(decl, f.name) for f in dataclasses.fields(decl)}
    return dict(vars(decl))


def content_hash(decl) -> str:
    """The sha256 of a declaration's content (module docstring).

    **Arguments:**

    - `decl`: a :class:`~fpijax.Plant`, :class:`~fpijax.Law`, :class:`~fpijax.Kinematic`
        or :class:`~fpijax.Nominal` (any dataclass declaration).

    **Returns:**

    The hex digest: equal for two declarations with the same content, in this process or
    another (it reads no addresses, file names or line numbers).
    """
    fields = _fields(decl)
    if "closed_form" in fields and fields["closed_form"] is not None:
        fields["closed_form"] = tuple(fields["closed_form"])
    hasher = _Hasher(_own_packages(decl))
    hasher.text("declaration", type(decl).__qualname__)
    hasher.walk(fields)
    return hasher.h.hexdigest()


# id(declaration) → (the declaration, its content when this process first ran it).
_FIRST_SEEN: dict[int, tuple[object, str]] = {}


class ContentChangedWarning(UserWarning):
    """A declaration's content changed after this process ran it (a global it reads was
    changed); the programs traced from the old content are dropped."""


def check_unchanged(decls) -> bool:
    """Whether every declaration has the content it had when this process first ran it.

    A declaration whose content changed since (a module global its functions read was
    assigned) gets one :class:`ContentChangedWarning`, and JAX's in-process caches are
    cleared (``jax.clear_caches``, only where JAX is already imported) so that the next
    compile traces the new content.

    **Arguments:**

    - `decls`: the declarations of a run (an iterable).

    **Returns:**

    True where none changed.
    """
    same = True
    for decl in decls:
        if decl is None or not dataclasses.is_dataclass(decl):
            continue
        now = content_hash(decl)
        first = _FIRST_SEEN.get(id(decl))
        if first is None or first[0] is not decl:
            _FIRST_SEEN[id(decl)] = (decl, now)
        elif first[1] != now:
            same = False
            _FIRST_SEEN[id(decl)] = (decl, now)
            warnings.warn(
                f"{type(decl).__name__.lower()} {decl.name!r} changed since this process "
                "first ran it (a global its functions read was assigned): the programs "
                "compiled from its old content are dropped and it is compiled again",
                ContentChangedWarning, stacklevel=3)
    if not same and "jax" in sys.modules:
        sys.modules["jax"].clear_caches()
    return same
