"""``fpijax.register``: one entry point for every kind of declaration (plant, law, kinematic
design, nominal trajectory), dispatched on the declaration's class. This module imports no JAX."""

from __future__ import annotations

from fpijax.kinematics import KINEMATICS
from fpijax.laws import LAWS
from fpijax.nominals import NOMINALS
from fpijax.plants import PLANTS


def _registry_of(decl):
    """(register, is_builtin) of the registry of ``decl``'s class."""
    for registry in (PLANTS, LAWS, KINEMATICS, NOMINALS):
        if isinstance(decl, registry.cls):
            return registry.register, registry.is_builtin
    raise TypeError(
        "register expects a fpijax.Plant, fpijax.Law, fpijax.Kinematic or fpijax.Nominal, got "
        f"{type(decl).__name__}"
    )


def register(decl, *, replace: bool = False):
    """Make a declaration selectable by its name; returns it.

    **Arguments:**

    - `decl`: a :class:`~fpijax.Plant` (``plant.type``), :class:`~fpijax.Law`
      (``controller.law``), :class:`~fpijax.Kinematic` (``controller.kinematic``) or
      :class:`~fpijax.Nominal` (``nominal.kind``).
    - `replace`: use ``decl`` instead of the declaration fpijax ships under its name, in
      this process.

    **Returns:**

    The declaration its name now means. A declaration is its content (its functions' code,
    the globals and closure values they read, its defaults and Params): one with the content
    of the declaration already under its name is that one, and that one is returned (a
    notebook cell re-runs). One with other content replaces it in this process, with one
    :class:`~fpijax.RedeclarationWarning`; a name fpijax ships is refused (ValueError)
    unless ``replace``.
    """
    return _registry_of(decl)[0](decl, replace=replace)


def is_builtin(decl) -> bool:
    """Whether ``decl`` is one of fpijax's own declarations (not a user's or a copy); False
    for a declaration of a class no registry here knows."""
    try:
        check = _registry_of(decl)[1]
    except TypeError:
        return False
    return check(decl)
