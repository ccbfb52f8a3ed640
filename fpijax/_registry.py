"""One naming rule for every kind of plug-in declaration: a name means one declaration.

A :class:`Registry` holds the declarations of one kind (plants, adaptive laws, kinematic
designs, nominals: each plug-in package holds one) from three sources: the ones fpijax ships
(imported on first use), the ones registered in this process (passed as objects or through
``fpijax.register``), and the ones installed packages declare under an entry-point group.

Declarations are values (fpijax/_content.py): one with the content of the declaration its
name means is that declaration, and registering it returns the one already there, so a
notebook cell that declares a plant re-runs. One with other content replaces it in this
process, with one :class:`RedeclarationWarning` naming it; a name fpijax ships is replaced
only on request (``replace=True``). This module imports no JAX.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Callable

from fpijax._content import content_hash


class RedeclarationWarning(UserWarning):
    """A declaration with other content took a name that meant another one in this process
    (a notebook cell edited and run again, a plug-in file edited): the new one is used from
    now on, and nothing compiled or cached for the old one is reused for it."""


_PACKAGE = os.path.dirname(os.path.realpath(__file__)) + os.sep


def _user_stacklevel() -> int:
    """The ``stacklevel`` of the first frame outside fpijax, seen from the warning's caller."""
    frame, level = sys._getframe(2), 2
    while frame is not None and os.path.realpath(frame.f_code.co_filename).startswith(_PACKAGE):
        frame, level = frame.f_back, level + 1
    return level

_SCANNED: tuple = (None, None)  # (what sys.path looked like, its entry points)


def _path_state() -> tuple:
    """sys.path with each folder's mtime: installing a distribution changes a folder's."""
    state = []
    for entry in sys.path:
        try:
            state.append((entry, os.stat(entry or ".").st_mtime_ns))
        except OSError:
            state.append((entry, None))
    return tuple(state)


def installed_entry_points():
    """Every installed entry point, scanned once while sys.path and its folders stay as they
    are: a scan reads every distribution's metadata (see docs/notes/perf.md, _registry.py)."""
    global _SCANNED
    state = _path_state()
    if _SCANNED[0] != state:
        from importlib.metadata import entry_points

        _SCANNED = (state, entry_points())
    return _SCANNED[1]


def is_shipped_object(obj, package: str, attr: str) -> bool:
    """Whether ``obj`` is the shipped declaration ``<package>.<obj.name>.<attr>``, looked up
    among the imported modules only (a shipped object exists only once its module is
    imported), so that a core class can tell without importing the plug-in package."""
    module = sys.modules.get(f"{package}.{obj.name}")
    return module is not None and getattr(module, attr, None) is obj


def module_attribute(package: str, attr: str) -> Callable[[str], object]:
    """A loader of shipped declarations, one module each, imported on first use.

    So ``fpijax keys`` or one plant's config imports no other plant's module.

    **Arguments:**

    - `package`: the plug-in package (``"fpijax.plants"``).
    - `attr`: the attribute each module declares (``"PLANT"``).

    **Returns:**

    ``name → <package>.<name>.<attr>``, for :class:`Registry`'s ``load_builtin``.
    """

    def load(name: str):
        import importlib

        return getattr(importlib.import_module(f"{package}.{name}"), attr)

    return load


class Registry:
    """Names → declarations of one kind.

    Every declaration has a ``name`` attribute, the name it is selected by.

    **Arguments:**

    - `kind`: what a declaration is called in messages (``"plant"``).
    - `cls`: the declaration's class (objects of any other class are refused).
    - `builtin`: the names fpijax ships, in listing order.
    - `load_builtin`: ``name → object`` for a shipped name, called on its first use
        (:func:`module_attribute`).
    - `group`: the entry-point group installed packages declare theirs under, or None.
    """

    def __init__(
        self,
        kind: str,
        cls: type,
        builtin: tuple[str, ...],
        load_builtin: Callable[[str], object],
        group: str | None = None,
    ):
        self.kind, self.cls, self.builtin, self.group = kind, cls, builtin, group
        self._load_builtin = load_builtin
        self._entries: dict[str, tuple[object, str]] = {}  # name → (object, where from)
        REGISTRIES.setdefault(cls, self)  # how an unpickled declaration finds its kind's

    # -- the three sources ---------------------------------------------------------------

    def _entry_points(self):
        if self.group is None:
            return ()
        return installed_entry_points().select(group=self.group)

    def _installed(self, name: str):
        """(object, where) of the installed entry point ``name``, or (None, None)."""
        for ep in self._entry_points():
            if ep.name == name:
                obj = ep.load()
                if not isinstance(obj, self.cls):
                    raise TypeError(
                        f"entry point {ep.value!r} ({self.group}) is not a "
                        f"fpijax.{self.cls.__name__}"
                    )
                return obj, f"installed by the entry point '{ep.name} = {ep.value}' ({self.group})"
        return None, None

    def _holder(self, name: str):
        """(object, where) that ``name`` means now, loading it if need be; (None, None)."""
        if name in self._entries:
            return self._entries[name]
        if name in self.builtin:
            return self._load_builtin(name), "shipped with fpijax"
        return self._installed(name)

    # -- the rule ------------------------------------------------------------------------

    def register(self, obj, *, replace: bool = False):
        """Bind a declaration's name to it in this process.

        **Arguments:**

        - `obj`: the declaration (of ``cls``).
        - `replace`: let ``obj`` replace the declaration fpijax ships under its name, in
            this process.

        **Returns:**

        The declaration the name now means: the one already there where it has ``obj``'s
        content (fpijax/_content.py), else ``obj``.

        **Raises:**

        - `TypeError` for an object of another class.
        - `ValueError` where the name is one fpijax ships, with other content, unless
            ``replace``.

        **Warns:**

        - :class:`RedeclarationWarning` where ``obj`` replaces a declaration of its name
            with other content (registered in this process, or installed).
        """
        if not isinstance(obj, self.cls):
            raise TypeError(
                f"register expects a fpijax.{self.cls.__name__}, got {type(obj).__name__}"
            )
        known, where = self._holder(obj.name)
        if known is obj:
            return obj
        if known is not None and content_hash(known) == content_hash(obj):
            return known  # the same declaration, declared again (a cell run twice)
        if known is not None and not replace and where == "shipped with fpijax":
            raise ValueError(
                f"a {self.kind} named {obj.name!r} is already shipped with fpijax, and yours has "
                f"other content; give yours another name (name=...), or, to use yours "
                f"instead in this process, call fpijax.register(your_{self.kind}, "
                f"replace=True) before using it"
            )
        if known is not None and not replace:  # replace=True asked for it: nothing to say
            warnings.warn(
                f"{self.kind} {obj.name!r} redeclared with other content: this process uses "
                f"the new declaration from now on (the old one was {where})",
                RedeclarationWarning,
                stacklevel=_user_stacklevel(),
            )
        self._entries[obj.name] = (obj, "registered in this process")
        return obj

    def get(self, name: str):
        """The declaration a name means, loading it on first use.

        **Arguments:**

        - `name`: the name it is selected by.

        **Returns:**

        The declaration.

        **Raises:**

        - `KeyError` if no source has the name.
        - `TypeError` if an installed entry point of the name is not a ``cls``.
        """
        known, where = self._holder(name)
        if known is None:
            raise KeyError(name)
        self._entries.setdefault(name, (known, where))  # load once: later, a dict lookup
        return known

    def registered(self, name: str):
        """The declaration ``name`` means in this process without loading anything, or None."""
        return self._entries.get(name, (None, None))[0]

    def names(self) -> tuple[str, ...]:
        """Every selectable name: shipped, registered and installed, in that order."""
        eps = (ep.name for ep in self._entry_points())
        return tuple(dict.fromkeys([*self.builtin, *self._entries, *eps]))

    def is_builtin(self, obj) -> bool:
        """Whether ``obj`` is fpijax's own declaration of its name (not a user's or a copy)."""
        return obj.name in self.builtin and obj is self._load_builtin(obj.name)

    def origin(self, obj) -> dict:
        """Where a declaration comes from, for a result's provenance.

        **Arguments:**

        - `obj`: a declaration of this kind.

        **Returns:**

        ``{"origin": "shipped"}``; ``{"origin": "entry point", "entry_point": "name =
        module:attr", "distribution": ..., "version": ...}``; ``{"origin": "plug-in file",
        "path": ...}`` for a declaration whose functions come from a file ``--plugin``
        imported; else ``{"origin": "object"}`` (registered or passed in this process).
        """
        if self.is_builtin(obj):
            return {"origin": "shipped"}
        for ep in self._entry_points():
            if ep.name == obj.name:
                try:
                    loaded = ep.load()
                except Exception:  # an entry point that fails to load made nothing here
                    continue
                if loaded is obj:
                    dist = getattr(ep, "dist", None)
                    return {"origin": "entry point", "entry_point": f"{ep.name} = {ep.value}",
                            "distribution": getattr(dist, "name", None),
                            "version": getattr(dist, "version", None)}
        held = PLUGIN_DECLARATIONS.get(id(obj))
        if held is not None and held[0] is obj:
            return {"origin": "plug-in file", "path": held[1]}
        return {"origin": "object"}


# The registry of each declaration class (the first made for it).
REGISTRIES: dict[type, Registry] = {}

# id → (declaration, the file ``--plugin`` declared it in) (fpijax/config/_register.py).
PLUGIN_DECLARATIONS: dict[int, tuple[object, str]] = {}
