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


# The outputs of divide_pair traced since the last computed_together: already one kernel.
_PAIRED: list = []


def divide_pair(a, b, d):
    """(a/d, b/d), bit for bit, from one XLA:CPU kernel: a + i·b divided by d + 0i.

    For a plant whose two accelerations end in the same division (arm2's by det M): one
    complex division computes both, so one kernel per RK4 stage evaluates the field, without
    :func:`computed_together`'s extra division (which then leaves the two alone).

    **Arguments:**

    - `a`, `b`: the numerators, float arrays of one shape and dtype.
    - `d`: the common divisor, of that shape and dtype.

    **Returns:**

    (a/d, b/d) (NaN in both where either numerator is infinite or NaN).
    """
    from jax import lax

    z = lax.complex(a, b) / lax.complex(d, jnp.zeros_like(d))
    pair = (lax.real(z), lax.imag(z))
    _PAIRED.extend(pair)
    return pair


def computed_together(values, inputs=()):
    """Mark the leaves of a tuple to be evaluated by one XLA:CPU kernel, in pairs.

    XLA's CPU fusion gives each output of an elementwise computation its own kernel, and
    each kernel recomputes what the outputs share: for a plant whose accelerations solve
    M(q)·q'' = rhs, every joint's kernel re-evaluates the trigonometry, M and det M. Two
    leaves a, b become one complex number a + i·b divided by a divisor that is 1 + 0i
    where neither is NaN (so that XLA neither folds it nor copies the division into its
    consumers): one kernel computes both, and the real and imaginary parts are read back.
    The complex division by 1 + 0i returns a and b bit for bit; the divisor is 2 where the
    first input is NaN (a diverged point: its values are read by nothing), and a NaN or
    infinity in a or b makes both NaN (the point diverges either way).

    **Arguments:**

    - `values`: a tuple of float arrays of one shape and dtype (a vector field's value).
    - `inputs`: leaves that are passed through unchanged (the state's own components, such
        as a velocity returned as a position's derivative): these are left alone, as are
        leaves that :func:`divide_pair` computed.

    **Returns:**

    ``values``, equal bit for bit where finite, the computed leaves paired in order (an odd
    one left as it is).
    """
    from jax import lax

    out = list(values)
    done = list(_PAIRED)  # from divide_pair: already computed by one kernel
    _PAIRED.clear()
    own = [i for i, v in enumerate(out)
           if not any(v is x for x in inputs) and not any(v is x for x in done)]
    for i, j in zip(own[0::2], own[1::2]):
        a, b = out[i], out[j]
        if jnp.result_type(a) != jnp.result_type(b) or jnp.shape(a) != jnp.shape(b):
            continue
        # The divisor reads an input, not a or b: a kernel that read a twice could not take
        # a's own division in (XLA fuses no expensive producer into a consumer that reuses it).
        probe = inputs[0] if inputs else a
        one = jnp.where(jnp.isnan(probe), 2.0, 1.0).astype(jnp.result_type(a))
        pair = lax.complex(a, b) / lax.complex(one, jnp.zeros_like(one))
        out[i], out[j] = lax.real(pair), lax.imag(pair)
    return tuple(out)
