"""The shipped adaptive laws: ``rotation`` (the paper's) and ``rfpt`` (docs/method.md)."""

from __future__ import annotations

LAW_NAMES = ("rotation", "rfpt")


def get_law(name: str):
    """The :class:`~fpijax._law.AdaptiveLaw` named ``name`` (imported on first use)."""
    if name == "rotation":
        from fpijax.laws.rotation import ROTATION

        return ROTATION
    if name == "rfpt":
        from fpijax.laws.rfpt import RFPT

        return RFPT
    raise KeyError(name)
