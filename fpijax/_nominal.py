"""Nominal trajectories (docs/method.md): y_N and its exact derivatives up to order r.

- ``vdp``: a shifted van der Pol oscillator, m·x'' + μ·(x² − a²)·x' + k·x = 0, integrated by
  RK4 with the control cycle; y_N = offset + shift + x, where the offset is the plant's
  (two_mass: its l2; others 0). Derivatives are Lie derivatives of the oscillator's vector
  field (a closed form up to order 4, tested equal to the nested-jvp chain).
- ``sine``: y_N = offset + amplitude·sin(omega·t + phase), derivatives in closed form.
- ``approach``: y_N = target + (start − target)·e^{−t/tau}·Σ_{k=0..r}(t/tau)^k/k!, a smooth
  move whose derivatives 1..r vanish at t = 0; derivatives by nested jvp in t (exact).

A kind is a :class:`NominalKind`: its keys, the defaults it has for any plant, and three pure
functions (``init``, ``chain``, ``advance``) over a small carry. sine and approach keys may be
one value or a list of m; vdp keys are scalars (with m > 1 every output follows one oscillator).
This module imports no JAX at import time.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

from fpijax._jnp import jnp


class NominalKind(NamedTuple):
    name: str
    keys: tuple[str, ...]
    defaults: Mapping[str, float]  # defaults for every plant (docs/method.md)
    units: Callable[[str, str], dict[str, str]]  # (y unit, t unit) → key → unit
    checks: Mapping[str, str]  # key → "positive" or "nonnegative"
    vector_keys: bool  # keys may be lists of m
    init: Callable  # p → carry
    chain: Callable  # (carry, t, p, order, offset) → (y_N, …, y_N^(order))
    advance: Callable  # (carry, p, dt, substeps) → carry

    @property
    def param_type(self):
        return _PARAM_TYPES[self.name]


# --- van der Pol -------------------------------------------------------------------------


def vdp_field(z, p):
    """dz/dt for z = (x, x')."""
    x, v = z
    return (v, -(p.mu * (x * x - p.a * p.a) * v + p.k * x) / p.m)


def vdp_closed_chain(z, p):
    """(x, x', x'', x''', x''''): the oscillator state z = (x, v) and its Lie derivatives."""
    x, v = z
    gap = x * x - p.a * p.a
    acc = -(p.mu * gap * v + p.k * x) / p.m
    jerk = -(p.mu * (2.0 * x * v * v + gap * acc) + p.k * v) / p.m
    snap = -(p.mu * (2.0 * v**3 + 6.0 * x * v * acc + gap * jerk) + p.k * acc) / p.m
    return (x, v, acc, jerk, snap)


def _vdp_chain(z, t, p, order, offset):
    if order <= 4:
        chain = vdp_closed_chain(z, p)[: order + 1]
    else:
        from fpijax._lie import lie_chain

        chain = lie_chain(lambda z: z[0], lambda z: vdp_field(z, p), z, order)
    return (offset + p.shift + chain[0], *chain[1:])


def _vdp_advance(z, p, dt, substeps):
    from fpijax._rk4 import rk4

    return rk4(lambda x: vdp_field(x, p), z, dt, substeps)


# --- sine ----------------------------------------------------------------------------------


def _sine_chain(_, t, p, order, offset):
    angle = p.omega * t + p.phase
    s, c = jnp.sin(angle), jnp.cos(angle)
    cycle = (s, c, -s, -c)  # d^j/dθ^j sin θ
    out = [p.offset + p.amplitude * s]
    scale = p.amplitude
    for j in range(1, order + 1):
        scale = scale * p.omega
        out.append(scale * cycle[j % 4])
    return tuple(out)


# --- approach ------------------------------------------------------------------------------


def _approach_chain(_, t, p, order, offset):
    import jax

    def y(t):
        x = t / p.tau
        term, total = 1.0 + 0.0 * x, 1.0 + 0.0 * x
        for k in range(1, order + 1):
            term = term * x / k
            total = total + term
        return p.target + (p.start - p.target) * jnp.exp(-x) * total

    out, f = [y(t)], y
    for _ in range(order):
        f = (lambda g: lambda t: jax.jvp(g, (t,), (jnp.ones_like(t),))[1])(f)
        out.append(f(t))
    return tuple(out)


def _no_carry(p):
    return ()


def _same(carry, p, dt, substeps):
    return carry


def _vdp_coefficient_units(y: str, t: str) -> dict[str, str]:
    """Units of the oscillator's m, k and mu. Only their ratios shape x(t): with x in metres
    and t in seconds they read as a mass, a stiffness and a damping (kg, N/m, N s/m³); for
    any other output, m is a pure number, k is 1/t² and mu 1/(y²·t)."""
    if (y, t) == ("m", "s"):
        return {"m": "kg", "k": "N/m", "mu": "N s/m^3"}
    y2 = f"({y})^2" if "/" in y else f"{y}^2"
    return {"m": "1", "k": f"1/{t}^2" if t else "1", "mu": f"1/({y2} {t})" if y and t else "1"}


KINDS: dict[str, NominalKind] = {
    "vdp": NominalKind(
        "vdp",
        ("m", "k", "a", "mu", "x0", "v0", "shift"),
        {"m": 5.0, "k": 500.0, "a": 0.01, "mu": 1.0e5, "x0": 1.0e-4, "v0": 0.0, "shift": 0.05},
        lambda y, t: {**_vdp_coefficient_units(y, t), "a": y, "x0": y, "v0": f"{y}/{t}",
                      "shift": y},
        {"m": "positive", "k": "positive", "a": "positive", "mu": "nonnegative"},
        False,
        lambda p: (p.x0, p.v0),
        _vdp_chain,
        _vdp_advance,
    ),
    "sine": NominalKind(
        "sine",
        ("amplitude", "omega", "phase", "offset"),
        {"phase": 0.0},
        lambda y, t: {"amplitude": y, "omega": f"rad/{t}", "phase": "rad", "offset": y},
        {},
        True,
        _no_carry,
        _sine_chain,
        _same,
    ),
    "approach": NominalKind(
        "approach",
        ("start", "target", "tau"),
        {},
        lambda y, t: {"start": y, "target": y, "tau": t},
        {"tau": "positive"},
        True,
        _no_carry,
        _approach_chain,
        _same,
    ),
}

_PARAM_TYPES: dict[str, Any] = {
    name: NamedTuple(f"{name.capitalize()}Params", [(k, Any) for k in kind.keys])
    for name, kind in KINDS.items()
}

