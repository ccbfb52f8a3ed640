"""Classical fourth-order Runge–Kutta over equal substeps (used for plant and nominal)."""

from __future__ import annotations

from typing import Callable

import jax


def rk4(f: Callable, x, dt, substeps: int):
    """Integrate dx/dt = f(x) over ``dt`` seconds in ``substeps`` equal RK4 steps.

    ``substeps`` is static (a Python int); the loop is unrolled, since it is short and
    unrolling lets XLA fuse the stages.
    """
    h = dt / substeps

    def step(x, _):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), None

    x, _ = jax.lax.scan(step, x, None, length=substeps, unroll=substeps <= 8)
    return x
