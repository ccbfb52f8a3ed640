"""Compute a value once in XLA's CPU kernels instead of once per consumer.

XLA's CPU fusion copies a cheap elementwise producer (a polynomial, a sum) into every
kernel that consumes it, and never copies an expensive one (a division, a square root): each
consumer kernel re-evaluates the cheap chain back to the nearest expensive value. For a
value with several consumers and a long cheap chain (the arcsin polynomial, read by the
adaptive law, σ_d's sum and its maximum) that is several evaluations per cycle. Dividing by
a divisor that XLA cannot prove to be 1 ends the chain: the value is computed and stored
once, and its consumers read it (see docs/notes/perf.md, _once.py, once_poly).
"""

from __future__ import annotations

from fpijax._jnp import jnp


def computed_once(x):
    """Mark a value to be evaluated once by XLA:CPU, not once per consumer kernel.

    The divisor is 1 for every x that is not NaN; XLA cannot fold it, so it keeps the
    division as the end of a kernel. Costs one division per element; its derivative is 1.

    **Arguments:**

    - `x`: any float array.

    **Returns:**

    x, bit for bit (x / 1; a NaN stays NaN).
    """
    return x / jnp.where(jnp.isnan(x), 2.0, 1.0)
