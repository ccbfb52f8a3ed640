"""How declarations pickle and copy: by reference where fpijax ships them, by value otherwise.

A shipped declaration pickles as its module attribute (``fpijax.plants.two_mass.PLANT``), so
it loads as the same object. Any other one pickles by value through cloudpickle, as Dask
does: its fields, with the functions that are not importable (a notebook's, a ``__main__``
script's, a lambda) carried as code and those that are (an installed package's) by
reference. Loaded in a process whose registry already holds a declaration of its name and
content, it is that one (fpijax/_content.py), so a copy stays the declaration it copied.
This module imports no JAX.
"""

from __future__ import annotations

import dataclasses
import importlib
import pickle

from fpijax._content import content_hash
from fpijax._registry import REGISTRIES, is_shipped_object

# The package and attribute of each kind's shipped modules, by class name.
_SHIPPED = {"Plant": ("fpijax.plants", "PLANT"), "Law": ("fpijax.laws", "LAW"),
            "Kinematic": ("fpijax.kinematics", "KINEMATIC"),
            "Nominal": ("fpijax.nominals", "NOMINAL")}


def reduce_declaration(decl, fields: dict | None = None) -> tuple:
    """The ``__reduce__`` of a declaration.

    **Arguments:**

    - `decl`: a Plant, Law, Kinematic or Nominal.
    - `fields`: its constructor arguments, where they are not its dataclass fields as they
        are (a Plant whose ``initial_state`` was the default).

    **Returns:**

    ``(callable, args)`` for pickle and copy.
    """
    package, attr = _SHIPPED[type(decl).__name__]
    if is_shipped_object(decl, package, attr):
        return (shipped, (package, decl.name, attr))
    import cloudpickle

    if fields is None:
        fields = {f.name: getattr(decl, f.name) for f in dataclasses.fields(decl)}
    fields = {k: dict(v) if isinstance(v, type(decl.params)) else v for k, v in fields.items()}
    return (rebuild, (type(decl), cloudpickle.dumps(fields)))


def shipped(package: str, name: str, attr: str):
    """A shipped declaration, by its module: ``<package>.<name>.<attr>``."""
    return getattr(importlib.import_module(f"{package}.{name}"), attr)


def rebuild(cls: type, payload: bytes):
    """A declaration pickled by value; the registered one where it has the same content."""
    decl = cls(**pickle.loads(payload))
    registry = REGISTRIES.get(cls)
    if registry is not None:
        known = registry.registered(decl.name)
        if known is not None and content_hash(known) == content_hash(decl):
            return known
    return decl


def values_of(cls: type, decl, attr: str) -> type:
    """Make the NamedTuple type a declaration derives (``decl.<attr>``, as ``param_type``)
    pickle: such a type is made at run time, so pickle cannot find it by name; its values
    travel with their declaration instead.

    **Arguments:**

    - `cls`: the NamedTuple type.
    - `decl`: the declaration that made it.
    - `attr`: the attribute of ``decl`` that holds it.

    **Returns:**

    ``cls``, whose instances now pickle as ``(decl, attr, values)``.
    """

    def __reduce__(values):
        return (declared_values, (decl, attr, tuple(values)))

    cls.__reduce__ = __reduce__
    return cls


def declared_values(decl, attr: str, values: tuple):
    """An instance of ``decl.<attr>`` (:func:`values_of`) holding ``values``."""
    return getattr(decl, attr)(*values)
