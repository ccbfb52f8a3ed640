"""Classical fourth-order Runge–Kutta over equal substeps (used for plant and nominal)."""

from __future__ import annotations

from collections.abc import Callable

import jax


def rk4(f: Callable, x, dt, substeps: int):
    """Integrate an autonomous ODE over one interval by classical fourth-order Runge–Kutta.

    Short loops (``substeps`` ≤ 8) are unrolled so that XLA can fuse the stages (see
    docs/notes/perf.md, _rk4.py).

    **Arguments:**

    - `f`: ``f(x) -> dx/dt``, a pytree of the structure of ``x``; an input held over the
        interval is closed over.
    - `x`: the start value, any pytree (the plant's state is a tuple of scalars, so that a
        batch stays a structure of arrays).
    - `dt`: the interval (time unit of ``f``).
    - `substeps`: the number of equal RK4 steps (a Python int: static).

    **Returns:**

    x at the end of the interval, the structure of ``x``.
    """
    h = dt / substeps
    tmap = jax.tree.map

    def step(x, _):
        k1 = f(x)
        k2 = f(tmap(lambda a, b: a + 0.5 * h * b, x, k1))
        k3 = f(tmap(lambda a, b: a + 0.5 * h * b, x, k2))
        k4 = f(tmap(lambda a, b: a + h * b, x, k3))
        new = tmap(
            lambda a, b1, b2, b3, b4: a + (h / 6.0) * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            x,
            k1,
            k2,
            k3,
            k4,
        )
        return new, None

    x, _ = jax.lax.scan(step, x, None, length=substeps, unroll=substeps <= 8)
    return x
