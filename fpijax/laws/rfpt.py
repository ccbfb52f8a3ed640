"""``rfpt``: Tar's Robust Fixed Point Transformation, per component (docs/method.md).

    r_def,n = (r_def,n−1 + K)·(1 + B·tanh(A·(r_real,n−1 − r_des,n))) − K

with K = ``controller.rfpt_K``, B = ``controller.rfpt_B``, A = ``controller.rfpt_A`` in the
units of r. Its fixed point r_real = r_des is where the bracket is 1. φ is 0 under rfpt, and
nothing is clipped.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from fpijax._law import AdaptiveLaw


class RfptState(NamedTuple):
    real: jnp.ndarray  # r_real,n−1 (r_real,−1 = 0)
    deformed: jnp.ndarray  # r_def,n−1 (r_def,−1 = 0)


def init(zero) -> RfptState:
    return RfptState(zero, zero)


def update(state: RfptState, r_des, ctrl):
    # (r + K)(1 + B·tanh) − K, written as r + (r + K)·B·tanh: the same number without the
    # cancellation of K (|K| = 1e4 against |r| ~ 1e-3 for bergman costs 1e-7 relative).
    step = ctrl.rfpt_B * jnp.tanh(ctrl.rfpt_A * (state.real - r_des))
    r_def = state.deformed + (state.deformed + ctrl.rfpt_K) * step
    return r_def, jnp.zeros((), r_def.dtype), jnp.zeros((), bool)


def observe(state: RfptState, r_real, r_def, ctrl) -> RfptState:
    return RfptState(r_real, r_def)


RFPT = AdaptiveLaw("rfpt", init, update, observe)
