"""``rfpt``: Tar's Robust Fixed Point Transformation, per component (docs/method.md).

    r_def,n = (r_def,n−1 + K)·(1 + B·tanh(A·(r_real,n−1 − r_des,n))) − K

with K = ``controller.rfpt_K``, B = ``controller.rfpt_B``, A = ``controller.rfpt_A`` in the
units of r. Its fixed point r_real = r_des is where the bracket is 1. φ is 0 under rfpt, and
nothing is clipped.
"""

from __future__ import annotations

from typing import NamedTuple

from fpijax._jnp import jnp
from fpijax._law import Law
from fpijax._plant import Param


class RfptState(NamedTuple):
    """The last cycle's responses, per component (unit of y^(r))."""

    real: jnp.ndarray  # r_real,n−1 (r_real,−1 = 0)
    deformed: jnp.ndarray  # r_def,n−1 (r_def,−1 = 0)


def init(zero) -> RfptState:
    """The state before cycle 0: r_real,−1 = r_def,−1 = 0 (``Law.init``)."""
    return RfptState(zero, zero)


def update(state: RfptState, r_des, p, n, tau):
    """RFPT's deformation (``Law.update``).

    **Arguments:**

    - `state`: the :class:`RfptState` after the last cycle.
    - `r_des`: r_des,n, a scalar or shape (m,) (unit of y^(r)).
    - `p`: ``p.rfpt_K`` (unit of y^(r)), ``p.rfpt_B`` (1), ``p.rfpt_A`` (1/unit of y^(r)).
    - `n`, `tau`: the cycle index and the control cycle (unused).

    **Returns:**

    (r_def, phi, overflow): r_def,n (the shape of r_des), φ = 0 and no clip (False).
    """
    # (r + K)(1 + B·tanh) − K, written as r + (r + K)·B·tanh: the same number without the
    # cancellation of K (|K| = 1e4 against |r| ~ 1e-3 for bergman costs 1e-7 relative).
    step = p.rfpt_B * jnp.tanh(p.rfpt_A * (state.real - r_des))
    r_def = state.deformed + (state.deformed + p.rfpt_K) * step
    return r_def, jnp.zeros((), r_def.dtype), jnp.zeros((), bool)


def observe(state: RfptState, r_real, r_def, p) -> RfptState:
    """The state for the next cycle: this cycle's r_real and r_def (``Law.observe``)."""
    return RfptState(r_real, r_def)


LAW = Law(
    name="rfpt",
    doc="Tar's Robust Fixed Point Transformation, per component",
    init=init,
    update=update,
    observe=observe,
    params={
        "rfpt_K": Param(-1.0e4, "{r}", -1e12, 1e12, "RFPT offset K"),
        "rfpt_B": Param(1.0, "", -1e3, 1e3, "RFPT gain B"),
        "rfpt_A": Param(5.0e-5, "1/({r})", -1e9, 1e9, "RFPT sensitivity A"),
    },
)
