"""``fpijax.register``: one entry point for every kind of declaration, dispatched on its class."""

from __future__ import annotations

from fpijax._nominal import Nominal, register_nominal
from fpijax._plant import Plant
from fpijax._plant import register as register_plant


def register(declaration, *, replace: bool = False):
    """Make a declaration selectable by its name; returns it.

    Arguments:
        declaration: a :class:`~fpijax.Plant` (``plant.type``) or a :class:`~fpijax.Nominal`
            (``nominal.kind``).
        replace: use this declaration under a name that already means another one, in this
            process (without it, that is refused).

    Returns:
        ``declaration``. Raises ValueError where its name already means a different
        declaration (shipped, installed or registered, whichever came first), TypeError for
        an object that is no declaration.
    """
    if isinstance(declaration, Nominal):
        return register_nominal(declaration, replace=replace)
    if isinstance(declaration, Plant):
        return register_plant(declaration, replace=replace)
    raise TypeError(
        f"register expects a fpijax.Plant or fpijax.Nominal, got {type(declaration).__name__}"
    )
