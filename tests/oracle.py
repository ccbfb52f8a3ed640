"""The tests' oracle: a plain-NumPy implementation of SPEC §1–§4 and §7–§8 (any plant, any law).

This is an independent implementation, written from ``shared/SPEC.md`` alone, to hold the
JAX package against. It imports nothing from ``fpijax`` and no JAX. It is generic: a plant
declares its parameters, vector field f(s, u; p), output h(s) and relative order r, and
everything else is derived from that declaration:

- the output derivatives y^(j) under a held input are exact Lie derivatives, computed by
  truncated-Taylor-series (Taylor-mode) forward differentiation of the plant's own f along
  its flow (:class:`Jet`, :func:`output_derivatives`) – no finite differences anywhere;
- the model's force need Q̂ = B̂⁻¹(r − Â) uses y^(r) = A(s) + B(s)·u, which is affine in u for
  every shipped plant: A = y^(r)(s, 0) and the columns of B are y^(r)(s, e_i) − A. For an
  affine map this is the Jacobian itself (not a difference approximation); the self-test
  checks the affinity and, for ``two_mass``, that Q̂ equals the closed form of SPEC §3.

Entry points::

    simulate({"plant.type": "duffing", "plant.k3": 15.0, "simulation.t_end": 5.0})
    simulate({...}, ratios=True)          # adds sigma_d_ratio, sigma_q_ratio (SPEC §8)

    python tests/oracle.py                # SPEC §6 and §7.5 check table (exit 1 on mismatch)

Choices where SPEC is silent (or where it could be read two ways):

- Every override is a dotted SPEC key (``plant.*``, ``model.*``, ``nominal.*``,
  ``controller.*``, ``simulation.*``, ``initial.<state>``); unknown keys raise ``ValueError``.
  ``model.b1``/``model.b2`` raise for ``two_mass`` (its model form is frictionless); for
  ``arm2`` b1, b2 are ordinary parameters of plant and model alike.
- Model parameters default to the plant TYPE's defaults, never to the given plant values
  (SPEC §7.1).
- ``initial.<state>`` replaces single components of the state computed from the nominal; the
  other components are not recomputed (``initial.q2`` alone does not move two_mass's q1).
- two_mass initial state: Newton on F1(Δ) = k2·(q2 − l2) from Δ = F2/k1, with F1' from a
  first-order jet, until the step is ≤ 1e-15·|Δ| (at most 100 steps). Exact plant parameters.
- r_real,−1 = r_def,−1 = 0 and Q_{−1} = 0 (they only matter for ``controller.start`` 0).
- Measure (step 1) uses the held input Q_{n−1}; the realized response (step 7) evaluates
  y^(r−1) at s_n and at s_{n+1} both under Q_n.
- Clipping (SPEC §3 step 4): the rotation's three inputs r_des,n, r_real,n−1 and r_def,n−1
  are each scaled to norm (1 − 1e-12)·D where their norm is ≥ D. ``overflow`` counts the
  cycles (t_n ≥ t_skip, before divergence) where any of them was clipped while the rotation
  law adapts (adaptive and n ≥ start). The metric angles clip the same way, uncounted.
  ``rfpt`` never clips, so its overflow stays 0.
- ``rotation`` with m = 1 uses the scalar form θ = arcsin(x/D) (φ signed); with m > 1 it uses
  the plane rotation of the augmented (m+1)-vectors (φ unsigned). Both are the same map for
  m = 1 (checked in the self-test). Where u ∥ w exactly, R is the identity.
- Divergence: the first cycle where s_{n+1}, Q_n or r_def,n is not finite, where
  max_i |e0,i| > error_limit (a NaN e0 included), or whose float arithmetic raises. The
  summaries cover the earlier cycles; with none, the max/rms summaries are NaN.
- error_rms is the rms over cycles of max_i |e0,i|; sigma_*_rms the rms over cycles.
- Nominal: a kind other than the plant's default kind starts from empty keys (``phase`` 0,
  and for ``vdp`` the SPEC §2 defaults); a missing key raises ``ValueError``. Choosing the
  default kind explicitly keeps its defaults. sine/approach keys may be lists of m.
- ``vdp`` is integrated with RK4 at the cycle's dt and substeps; its derivatives are the Lie
  chain of the oscillator's field at the integrated state (Taylor mode, like the plant).
  ``sine`` and ``approach`` are analytic at t_n = n·τ.
- §8 floor run: the same overrides with every plant parameter set to the model's value and
  the plant-only keys (two_mass b1, b2) at 0; ``initial.*``, nominal, controller and
  simulation unchanged. If the floor run diverges, both ratios are NaN.
"""

from __future__ import annotations

import math
import sys
import time
from types import SimpleNamespace

import numpy as np

#: Relative margin of the norm clip, SPEC §3 step 4.
CLIP = 1.0 - 1.0e-12

# ======================================================================================
# Truncated Taylor series in time (forward mode): the engine of every Lie derivative
# ======================================================================================


class Jet:
    """A truncated Taylor polynomial c[0] + c[1]·t + … + c[d]·t^d with float coefficients.

    Arithmetic with Jets (or floats, as constants) propagates the Taylor coefficients
    exactly; a plant's f written with + − * / and :func:`sqrt`, :func:`sin`, :func:`cos`
    works on floats (RK4) and on Jets (Lie derivatives) alike.
    """

    __slots__ = ("c",)

    def __init__(self, c):
        self.c = list(c)

    # -- linear operations --------------------------------------------------------------
    def __add__(self, o):
        if isinstance(o, Jet):
            return Jet([a + b for a, b in zip(self.c, o.c)])
        c = self.c[:]
        c[0] = c[0] + o
        return Jet(c)

    __radd__ = __add__

    def __sub__(self, o):
        if isinstance(o, Jet):
            return Jet([a - b for a, b in zip(self.c, o.c)])
        c = self.c[:]
        c[0] = c[0] - o
        return Jet(c)

    def __rsub__(self, o):
        c = [-a for a in self.c]
        c[0] = c[0] + o
        return Jet(c)

    def __neg__(self):
        return Jet([-a for a in self.c])

    # -- products and quotients (Cauchy products) -----------------------------------------
    def __mul__(self, o):
        if isinstance(o, Jet):
            a, b = self.c, o.c
            n = min(len(a), len(b))
            return Jet([sum(a[i] * b[k - i] for i in range(k + 1)) for k in range(n)])
        return Jet([a * o for a in self.c])

    __rmul__ = __mul__

    def __truediv__(self, o):
        if isinstance(o, Jet):
            a, b = self.c, o.c
            n = min(len(a), len(b))
            q: list[float] = []
            for k in range(n):
                q.append((a[k] - sum(q[i] * b[k - i] for i in range(k))) / b[0])
            return Jet(q)
        return Jet([a / o for a in self.c])

    def __rtruediv__(self, o):
        return Jet([o] + [0.0] * (len(self.c) - 1)) / self

    # -- elementary functions -----------------------------------------------------------
    def sqrt(self):
        a = self.c
        s = [math.sqrt(a[0])]
        for k in range(1, len(a)):
            s.append((a[k] - sum(s[i] * s[k - i] for i in range(1, k))) / (2.0 * s[0]))
        return Jet(s)

    def sincos(self):
        a = self.c
        s, c = [math.sin(a[0])], [math.cos(a[0])]
        for k in range(1, len(a)):
            s.append(sum(j * a[j] * c[k - j] for j in range(1, k + 1)) / k)
            c.append(-sum(j * a[j] * s[k - j] for j in range(1, k + 1)) / k)
        return Jet(s), Jet(c)

    def __repr__(self):
        return f"Jet({self.c})"


def value(x):
    """The value (0-th coefficient) of a Jet, or the float itself."""
    return x.c[0] if isinstance(x, Jet) else x


def sqrt(x):
    return x.sqrt() if isinstance(x, Jet) else math.sqrt(x)


def sin(x):
    return x.sincos()[0] if isinstance(x, Jet) else math.sin(x)


def cos(x):
    return x.sincos()[1] if isinstance(x, Jet) else math.cos(x)


def taylor_flow(f, s, order):
    """Taylor coefficients (to ``order``) of the solution of s' = f(s) through s at t = 0.

    Coefficient k of f(S) needs only coefficients 0..k of S, so one pass of f per order:
    S_{k+1} = f(S)_k / (k + 1). Returns the state as Jets of degree ``order``.
    """
    S = [Jet([float(x)]) for x in s]
    for k in range(order):
        F = f(S)
        S = [
            Jet(Si.c + [(Fi.c[k] if isinstance(Fi, Jet) else (Fi if k == 0 else 0.0)) / (k + 1)])
            for Si, Fi in zip(S, F)
        ]
    return S


def lie_chain(f, h, s, order):
    """y^(j) = L_f^j h at s, j = 0..order, as an array (order + 1, m): exact to rounding."""
    S = taylor_flow(f, s, order)
    Y = h(S)
    out = np.empty((order + 1, len(Y)))
    for i, y in enumerate(Y):
        c = y.c if isinstance(y, Jet) else [y] + [0.0] * order
        for j in range(order + 1):
            out[j, i] = math.factorial(j) * c[j]
    return out


def rk4(f, s, tau, substeps):
    """Classic RK4 of s' = f(s) over τ in ``substeps`` equal steps (floats)."""
    h = tau / substeps
    s = list(s)
    for _ in range(substeps):
        k1 = f(s)
        k2 = f([x + 0.5 * h * k for x, k in zip(s, k1)])
        k3 = f([x + 0.5 * h * k for x, k in zip(s, k2)])
        k4 = f([x + h * k for x, k in zip(s, k3)])
        s = [x + h / 6.0 * (a + 2.0 * b + 2.0 * c + d) for x, a, b, c, d in zip(s, k1, k2, k3, k4)]
    return s


# ======================================================================================
# Plants (SPEC §1, §7.4): declaration = states, m, r, parameters, f, h, initial state
# ======================================================================================


class Plant:
    """The plant contract of SPEC §7.1. Subclasses fill the class attributes and f, h."""

    name: str
    states: tuple[str, ...]
    m: int
    r: int
    #: parameter -> (default, unit, (low, high)); the range is closed, None = unbounded
    params: dict[str, tuple[float, str, tuple]]
    #: parameters of the exact plant that the model form does not have
    plant_only: tuple[str, ...] = ()
    nominal_kind: str
    nominal_defaults: dict
    controller_defaults: dict
    simulation_defaults: dict

    def defaults(self) -> dict[str, float]:
        return {k: v[0] for k, v in self.params.items()}

    def model_keys(self) -> tuple[str, ...]:
        return tuple(k for k in self.params if k not in self.plant_only)

    def f(self, s, u, p):  # pragma: no cover - abstract
        raise NotImplementedError

    def h(self, s, p):  # pragma: no cover - abstract
        raise NotImplementedError

    def initial_state(self, p, yN0, yN1) -> list[float]:
        """Default initial state from the nominal's value yN0 and first derivative yN1."""
        raise NotImplementedError


def _get(p, k):
    """Parameter k of p, 0 where the model form lacks it (friction of two_mass)."""
    return p.get(k, 0.0)


class TwoMass(Plant):
    """SPEC §1: wall — spring 2 — m2 (q2) — spring 1 — m1 (q1) ← Q; y = q2; r = 4."""

    name = "two_mass"
    states = ("q1", "q2", "v1", "v2")
    m, r = 1, 4
    params = {
        "m1": (1.0, "kg", (0.0, None)),
        "m2": (1.0, "kg", (0.0, None)),
        "k1": (100.0, "N/m", (0.0, None)),
        "k2": (100.0, "N/m", (0.0, None)),
        "kc": (100.0, "N/m", (0.0, None)),
        "k6": (1.0e12, "N/m^6", (0.0, None)),
        "eps": (1.0e-4, "m", (0.0, None)),
        "l1": (0.1, "m", (None, None)),
        "l2": (0.1, "m", (None, None)),
        "b1": (0.0, "N s/m", (0.0, None)),
        "b2": (0.0, "N s/m", (0.0, None)),
    }
    plant_only = ("b1", "b2")
    nominal_kind = "vdp"
    nominal_defaults: dict = {}  # the SPEC §2 defaults
    controller_defaults = {"Lambda": 20.0, "D": 1.0e4, "D_q": 1.0e3}
    simulation_defaults = {"t_end": 10.0, "dt": 1.0e-3, "substeps": 4, "error_limit": 1.0}

    @staticmethod
    def spring1(delta, p):
        """F1(Δ) = k1 Δ + (kc − k1) σ(Δ) − k6 σ(Δ)⁶, σ(Δ) = ½(Δ − √(Δ² + ε²)) (N).

        For Δ ≥ 0 σ is evaluated in the conjugate form −½ε²/(Δ + √(Δ²+ε²)) (the same
        analytic function, without the cancellation).
        """
        eps = p["eps"]
        R = sqrt(delta * delta + eps * eps)
        if value(delta) >= 0.0:
            sig = -0.5 * eps * eps / (delta + R)
        else:
            sig = 0.5 * (delta - R)
        s2 = sig * sig
        return p["k1"] * delta + (p["kc"] - p["k1"]) * sig - p["k6"] * (s2 * s2 * s2)

    def f(self, s, u, p):
        q1, q2, v1, v2 = s
        link = self.spring1(q1 - q2 - p["l1"], p) + _get(p, "b1") * (v1 - v2)
        a1 = (u[0] - link) / p["m1"]
        a2 = (link - p["k2"] * (q2 - p["l2"]) - _get(p, "b2") * v2) / p["m2"]
        return [v1, v2, a1, a2]

    def h(self, s, p):
        return [s[1]]

    def initial_state(self, p, yN0, yN1):
        q2, v = float(yN0[0]), float(yN1[0])
        target = p["k2"] * (q2 - p["l2"])  # F2(q2 − l2)
        delta = target / p["k1"]
        for _ in range(100):
            F = self.spring1(Jet([delta, 1.0]), p)  # value and F1'(Δ)
            step = (F.c[0] - target) / F.c[1]
            delta -= step
            if abs(step) <= 1e-15 * abs(delta):
                break
        return [q2 + p["l1"] + delta, q2, v, v]


class Duffing(Plant):
    """SPEC §7.4: m x'' = u − b x' − k x − k3 x³; y = x; r = 2."""

    name = "duffing"
    states = ("x", "v")
    m, r = 1, 2
    params = {
        "m": (1.0, "kg", (0.0, None)),
        "b": (0.1, "N s/m", (None, None)),
        "k": (1.0, "N/m", (None, None)),
        "k3": (10.0, "N/m^3", (None, None)),
    }
    nominal_kind = "sine"
    nominal_defaults = {"amplitude": 1.0, "omega": 1.0, "phase": 0.0, "offset": 0.0}
    controller_defaults = {"Lambda": 5.0, "D": 100.0, "D_q": 1000.0}
    simulation_defaults = {"t_end": 20.0, "dt": 1.0e-3, "substeps": 4, "error_limit": 10.0}

    def f(self, s, u, p):
        x, v = s
        return [v, (u[0] - p["b"] * v - p["k"] * x - p["k3"] * (x * x * x)) / p["m"]]

    def h(self, s, p):
        return [s[0]]

    def initial_state(self, p, yN0, yN1):
        return [float(yN0[0]), float(yN1[0])]


class Arm2(Plant):
    """SPEC §7.4: planar two-link arm, point masses at the link ends; y = (q1, q2); r = 2."""

    name = "arm2"
    states = ("q1", "q2", "w1", "w2")
    m, r = 2, 2
    params = {
        "m1": (1.0, "kg", (0.0, None)),
        "m2": (1.0, "kg", (0.0, None)),
        "a1": (1.0, "m", (0.0, None)),
        "a2": (1.0, "m", (0.0, None)),
        "g": (9.81, "m/s^2", (None, None)),
        "b1": (0.0, "N m s", (None, None)),
        "b2": (0.0, "N m s", (None, None)),
    }
    nominal_kind = "sine"
    nominal_defaults = {
        "amplitude": [0.5, 0.8],
        "omega": [1.0, 1.5],
        "phase": [0.0, 0.0],
        "offset": [0.3, 0.5],
    }
    controller_defaults = {"Lambda": 10.0, "D": 100.0, "D_q": 3000.0}
    simulation_defaults = {"t_end": 10.0, "dt": 1.0e-3, "substeps": 4, "error_limit": 10.0}

    def f(self, s, u, p):
        q1, q2, w1, w2 = s
        m1, m2, a1, a2, g = p["m1"], p["m2"], p["a1"], p["a2"], p["g"]
        s2, c2 = sin(q2), cos(q2)
        M11 = (m1 + m2) * a1 * a1 + m2 * a2 * a2 + 2.0 * m2 * a1 * a2 * c2
        M12 = m2 * a2 * a2 + m2 * a1 * a2 * c2
        M22 = m2 * a2 * a2
        hh = m2 * a1 * a2 * s2
        cor1 = -hh * (2.0 * w1 * w2 + w2 * w2)
        cor2 = hh * (w1 * w1)
        c12 = cos(q1 + q2)
        g1 = (m1 + m2) * g * a1 * cos(q1) + m2 * g * a2 * c12
        g2 = m2 * g * a2 * c12
        rhs1 = u[0] - cor1 - g1 - p["b1"] * w1
        rhs2 = u[1] - cor2 - g2 - p["b2"] * w2
        det = M11 * M22 - M12 * M12
        return [w1, w2, (M22 * rhs1 - M12 * rhs2) / det, (M11 * rhs2 - M12 * rhs1) / det]

    def h(self, s, p):
        return [s[0], s[1]]

    def initial_state(self, p, yN0, yN1):
        return [float(yN0[0]), float(yN0[1]), float(yN1[0]), float(yN1[1])]


class Bergman(Plant):
    """SPEC §7.4: Bergman's minimal glucose–insulin model with a meal; y = G; r = 3 (min)."""

    name = "bergman"
    states = ("G", "X", "I", "M")
    m, r = 1, 3
    params = {
        "p1": (0.028735, "1/min", (None, None)),
        "p2": (0.028344, "1/min", (None, None)),
        "p3": (5.035e-5, "1/min^2 per uU/mL", (None, None)),
        "n": (0.0926, "1/min", (None, None)),
        "VI": (12000.0, "mL", (0.0, None)),
        "Gb": (140.0, "mg/dL", (None, None)),
        "Ib": (15.0, "uU/mL", (None, None)),
        "w": (1.0, "1", (None, None)),
        "meal_tau": (20.0, "min", (0.0, None)),
    }
    nominal_kind = "approach"
    nominal_defaults = {"start": 140.0, "target": 100.0, "tau": 30.0}
    controller_defaults = {"Lambda": 0.05, "D": 1.0, "D_q": 1.0e7}
    simulation_defaults = {"t_end": 600.0, "dt": 1.0, "substeps": 4, "error_limit": 200.0}

    def f(self, s, u, p):
        G, X, I, M = s
        return [
            -p["p1"] * (G - p["Gb"]) - X * G + p["w"] * M,
            -p["p2"] * X + p["p3"] * (I - p["Ib"]),
            -p["n"] * (I - p["Ib"]) + u[0] / p["VI"],
            -M / p["meal_tau"],
        ]

    def h(self, s, p):
        return [s[0]]

    def initial_state(self, p, yN0, yN1):
        return [float(yN0[0]), 0.0, p["Ib"], 0.0]


PLANTS: dict[str, Plant] = {c.name: c() for c in (TwoMass, Duffing, Arm2, Bergman)}


def output_derivatives(plant: Plant, s, u, p, order):
    """y^(j)(s, u), j = 0..order, (order + 1, m): Lie derivatives of h along f under held u."""
    u = [float(x) for x in u]
    return lie_chain(lambda S: plant.f(S, u, p), lambda S: plant.h(S, p), s, order)


def affine_response(plant: Plant, s, p):
    """(A, B) with y^(r)(s, u) = A + B·u: A = y^(r)(s, 0), B[:, i] = y^(r)(s, e_i) − A."""
    m, r = plant.m, plant.r
    A = output_derivatives(plant, s, np.zeros(m), p, r)[r]
    B = np.empty((m, m))
    for i in range(m):
        B[:, i] = output_derivatives(plant, s, np.eye(m)[i], p, r)[r] - A
    return A, B


def force_need(A, B, r):
    """Q̂ = B⁻¹(r − A) (SPEC §7.1)."""
    if B.shape == (1, 1):
        return np.array([(r[0] - A[0]) / B[0, 0]])
    return np.linalg.solve(B, r - A)


# ======================================================================================
# Nominal trajectories (SPEC §2, §7.3): y_N and its exact derivatives to order r at t_n
# ======================================================================================

VDP_DEFAULTS = {
    "m": 5.0,
    "k": 500.0,
    "a": 0.01,
    "mu": 1.0e5,
    "x0": 1.0e-4,
    "v0": 0.0,
    "shift": 0.05,
}
NOMINAL_KEYS = {
    "vdp": tuple(VDP_DEFAULTS),
    "sine": ("amplitude", "omega", "phase", "offset"),
    "approach": ("start", "target", "tau"),
}


class VdpNominal:
    """q_N = offset + x(t), m x'' + μ (x² − a²) x' + k x = 0, RK4-integrated per cycle."""

    def __init__(self, keys, offset, m, r, tau, substeps):
        self.k = {name: float(keys[name]) for name in VDP_DEFAULTS}
        self.offset, self.m, self.r, self.tau, self.substeps = offset, m, r, tau, substeps
        self.state = [self.k["x0"], self.k["v0"]]

    def field(self, s):
        x, v = s
        k = self.k
        return [v, -(k["mu"] * (x * x - k["a"] * k["a"]) * v + k["k"] * x) / k["m"]]

    def derivatives(self, n):
        d = lie_chain(self.field, lambda S: [S[0]], self.state, self.r)[:, 0]
        d[0] += self.offset
        return np.repeat(d[:, None], self.m, axis=1)

    def advance(self):
        self.state = rk4(self.field, self.state, self.tau, self.substeps)


class SineNominal:
    """y_N = offset + amplitude·sin(omega·t + phase), derivatives analytic."""

    def __init__(self, keys, m, r, tau):
        self.A, self.w, self.ph, self.off = (
            np.broadcast_to(np.asarray(keys[k], float), (m,)).copy()
            for k in ("amplitude", "omega", "phase", "offset")
        )
        self.m, self.r, self.tau = m, r, tau

    def derivatives(self, n):
        arg = self.w * (n * self.tau) + self.ph
        sn, cs = np.sin(arg), np.cos(arg)
        cyc = (sn, cs, -sn, -cs)
        out = np.empty((self.r + 1, self.m))
        for j in range(self.r + 1):
            out[j] = self.A * self.w**j * cyc[j % 4]
        out[0] += self.off
        return out

    def advance(self):
        pass


class ApproachNominal:
    """y_N = target + (start − target)·e^{−z}·Σ_{k≤r} z^k/k!, z = t/tau (derivatives 1..r
    vanish at t = 0). With g(z) = e^{−z}P_r(z): g' = −e^{−z}z^r/r! and, for j ≥ 1,
    g^(j) = −Σ_{i<j} C(j−1, i)(−1)^{j−1−i} e^{−z} z^{r−i}/(r−i)!.
    """

    def __init__(self, keys, m, r, tau_cycle):
        self.S, self.T, self.tc = (
            np.broadcast_to(np.asarray(keys[k], float), (m,)).copy()
            for k in ("start", "target", "tau")
        )
        self.m, self.r, self.dt = m, r, tau_cycle

    def derivatives(self, n):
        r = self.r
        z = (n * self.dt) / self.tc
        ez = np.exp(-z)
        out = np.empty((r + 1, self.m))
        out[0] = self.T + (self.S - self.T) * ez * sum(
            z**k / math.factorial(k) for k in range(r + 1)
        )
        for j in range(1, r + 1):
            g = (
                -sum(
                    math.comb(j - 1, i)
                    * (-1.0) ** (j - 1 - i)
                    * z ** (r - i)
                    / math.factorial(r - i)
                    for i in range(j)
                )
                * ez
            )
            out[j] = (self.S - self.T) * g / self.tc**j
        return out

    def advance(self):
        pass


# ======================================================================================
# Augmentation, angles and the adaptive laws (SPEC §3 step 4, §4, §7.1, §7.2)
# ======================================================================================


def clip(x, D):
    """Scale x to norm (1 − 1e-12)·D where |x| ≥ D; return (x, clipped)."""
    nx = float(np.sqrt(np.dot(x, x)))
    if nx >= D:
        return x * (CLIP * D / nx), True
    return x, False


def _aug_diff(a, b, D):
    """A(a) and A(b) (unnormalised) with the stable difference of their last components.

    Returns (ca, cb, cb − ca) where c = √(D² − |x|²); cb − ca = (|a|² − |b|²)/(ca + cb).
    """
    ca = math.sqrt((D - math.sqrt(np.dot(a, a))) * (D + math.sqrt(np.dot(a, a))))
    cb = math.sqrt((D - math.sqrt(np.dot(b, b))) * (D + math.sqrt(np.dot(b, b))))
    return ca, cb, float(np.dot(a - b, a + b)) / (ca + cb)


def aug_angle(a, b, D):
    """∠_D(a, b) = 2·atan2(|â − b̂|, |â + b̂|), â = A(a)/D (inputs clipped, not counted)."""
    a, _ = clip(np.asarray(a, float), D)
    b, _ = clip(np.asarray(b, float), D)
    ca, cb, dc = _aug_diff(a, b, D)
    num = math.hypot(float(np.sqrt(np.dot(a - b, a - b))), dc)
    den = math.hypot(float(np.sqrt(np.dot(a + b, a + b))), ca + cb)
    return 2.0 * math.atan2(num, den)


def rotate_general(r_real_prev, r_des, r_def_prev, lam, D):
    """Plane rotation of augmented (m+1)-vectors: rotate A(r_def,n−1) by λ·φ in the plane of
    u = A(r_real,n−1)/D and w = A(r_des,n)/D, φ = ∠(u, w); return (r_def, φ).

    R(α)z = z + (cos α − 1)[(u·z)u + (v̂·z)v̂] + sin α[(u·z)v̂ − (v̂·z)u], v = w − (u·w)u,
    computed as v = (w − u) − ((w − u)·u)u with the stable w − u.
    """
    a, b = r_real_prev, r_des
    ca, cb, dc = _aug_diff(a, b, D)
    u = np.append(a, ca) / D
    diff = np.append(b - a, dc) / D  # w − u (stable: dc = cb − ca)
    phi = aug_angle(a, b, D)
    z = np.append(
        r_def_prev,
        math.sqrt(
            (D - math.sqrt(np.dot(r_def_prev, r_def_prev)))
            * (D + math.sqrt(np.dot(r_def_prev, r_def_prev)))
        ),
    )
    v = diff - np.dot(diff, u) * u
    nv = float(np.sqrt(np.dot(v, v)))
    if nv == 0.0:
        return r_def_prev.copy(), phi
    vh = v / nv
    al = lam * phi
    uz, vz = float(np.dot(u, z)), float(np.dot(vh, z))
    zr = z + (math.cos(al) - 1.0) * (uz * u + vz * vh) + math.sin(al) * (uz * vh - vz * u)
    return zr[:-1], phi


def rotate_scalar(r_real_prev, r_des, r_def_prev, lam, D):
    """m = 1: r_def = D·sin(θ(r_def,n−1) + λ(θ(r_des,n) − θ(r_real,n−1))), θ = arcsin(x/D)."""
    phi = math.asin(r_des[0] / D) - math.asin(r_real_prev[0] / D)
    return np.array([D * math.sin(math.asin(r_def_prev[0] / D) + lam * phi)]), phi


def kinematic_coefficients(lambdas):
    """[c_0, c_1, …, c_r] of s^(r+1) + c_r s^r + … + c_0 = Π(s + Λ_i)."""
    poly = np.array([1.0])  # highest power first
    for lam in lambdas:
        poly = np.convolve(poly, [1.0, lam])
    return poly[1:][::-1].copy()  # c_0 … c_r


# ======================================================================================
# Configuration
# ======================================================================================

CONTROLLER_COMMON = {
    "law": "rotation",
    "adaptive": True,
    "lam": 0.5,
    "start": 1,
    "response": "average",
    "rfpt_K": -1.0e4,
    "rfpt_B": 1.0,
    "rfpt_A": 5.0e-5,
}
SIMULATION_COMMON = {"t_skip": 0.0}


def build_config(overrides: dict | None) -> SimpleNamespace:
    """Merge the plant type's defaults with dotted SPEC keys into one namespace."""
    ov = dict(overrides or {})
    ptype = ov.pop("plant.type", "two_mass")
    if ptype not in PLANTS:
        raise ValueError(f"unknown plant.type {ptype!r}")
    plant = PLANTS[ptype]
    p = plant.defaults()
    mp = {k: p[k] for k in plant.model_keys()}
    ctrl = {**CONTROLLER_COMMON, **plant.controller_defaults}
    sim = {**SIMULATION_COMMON, **plant.simulation_defaults}
    kind = ov.pop("nominal.kind", plant.nominal_kind)
    if kind not in NOMINAL_KEYS:
        raise ValueError(f"unknown nominal.kind {kind!r}")
    if kind == plant.nominal_kind:
        nom = dict(plant.nominal_defaults)
    else:
        nom = {"phase": 0.0} if kind == "sine" else {}
    if kind == "vdp":
        nom = {**VDP_DEFAULTS, **nom}
    initial: dict[str, float] = {}
    for key, val in ov.items():
        section, _, name = key.partition(".")
        if section == "plant":
            if name not in p:
                raise ValueError(f"unknown key {key!r} for plant.type {ptype}")
            p[name] = float(val)
        elif section == "model":
            if name not in mp:
                raise ValueError(f"unknown key {key!r}: not a parameter of the {ptype} model form")
            mp[name] = float(val)
        elif section == "nominal":
            if name not in NOMINAL_KEYS[kind]:
                raise ValueError(f"unknown key {key!r} for nominal.kind {kind}")
            nom[name] = val
        elif section == "controller":
            if name not in ctrl:
                raise ValueError(f"unknown key {key!r}")
            ctrl[name] = val
        elif section == "simulation":
            if name not in sim:
                raise ValueError(f"unknown key {key!r}")
            sim[name] = val
        elif section == "initial":
            if name not in plant.states:
                raise ValueError(f"unknown key {key!r}: states are {plant.states}")
            initial[name] = float(val)
        else:
            raise ValueError(f"unknown key {key!r}")
    for name, (_, unit, (lo, hi)) in plant.params.items():
        for which, d in (("plant", p), ("model", mp)):
            if name in d and (
                (lo is not None and d[name] < lo) or (hi is not None and d[name] > hi)
            ):
                raise ValueError(f"{which}.{name} = {d[name]} {unit} is outside [{lo}, {hi}]")
    missing = [k for k in NOMINAL_KEYS[kind] if k not in nom]
    if missing:
        raise ValueError(f"nominal.kind {kind} needs the keys {missing}")
    lam = ctrl["Lambda"]
    lambdas = [float(lam)] * (plant.r + 1) if np.isscalar(lam) else [float(v) for v in lam]
    if len(lambdas) != plant.r + 1:
        raise ValueError(f"controller.Lambda must be one value or a list of {plant.r + 1}")
    if ctrl["law"] not in ("rotation", "rfpt"):
        raise ValueError("controller.law must be 'rotation' or 'rfpt'")
    if ctrl["response"] not in ("average", "start"):
        raise ValueError("controller.response must be 'average' or 'start'")
    tau = float(sim["dt"])
    return SimpleNamespace(
        plant=plant,
        p=p,
        mp=mp,
        kind=kind,
        nominal=nom,
        initial=initial,
        c=kinematic_coefficients(lambdas),
        law=ctrl["law"],
        adaptive=bool(ctrl["adaptive"]),
        lam=float(ctrl["lam"]),
        start=int(ctrl["start"]),
        average=ctrl["response"] == "average",
        D=float(ctrl["D"]),
        D_q=float(ctrl["D_q"]),
        rfpt=(float(ctrl["rfpt_K"]), float(ctrl["rfpt_B"]), float(ctrl["rfpt_A"])),
        tau=tau,
        n_cycles=int(round(float(sim["t_end"]) / tau)),
        substeps=int(sim["substeps"]),
        error_limit=float(sim["error_limit"]),
        t_skip=float(sim["t_skip"]),
    )


def make_nominal(cfg):
    plant = cfg.plant
    if cfg.kind == "vdp":
        shift = float(cfg.nominal["shift"])
        offset = cfg.p["l2"] + shift if plant.name == "two_mass" else shift
        for k in VDP_DEFAULTS:
            if not np.isscalar(cfg.nominal[k]):
                raise ValueError(f"nominal.{k} of vdp is a scalar")
        return VdpNominal(cfg.nominal, offset, plant.m, plant.r, cfg.tau, cfg.substeps)
    if cfg.kind == "sine":
        return SineNominal(cfg.nominal, plant.m, plant.r, cfg.tau)
    return ApproachNominal(cfg.nominal, plant.m, plant.r, cfg.tau)


# ======================================================================================
# The closed loop (SPEC §3, §4)
# ======================================================================================


def run(cfg) -> dict:
    """One run: the initial state, then SPEC §3 steps 1–7 for n = 0..N−1 (:func:`_cycles`)."""
    plant = cfg.plant
    nominal = make_nominal(cfg)
    yN = nominal.derivatives(0)
    s = plant.initial_state(cfg.p, yN[0], yN[1])
    for name, val in cfg.initial.items():  # initial.<state> replaces single components
        s[plant.states.index(name)] = val
    with np.errstate(all="ignore"):  # a diverging run may produce inf/NaN on its way out
        return _cycles(cfg, nominal, s)


def _cycles(cfg, nominal, s) -> dict:
    """The control cycles from state s, with the summaries of §4 / §7.1 in the carry."""
    plant, p, mp = cfg.plant, cfg.p, cfg.mp
    m, r, tau, D, c = plant.m, plant.r, cfg.tau, cfg.D, cfg.c
    K, Bf, Af = cfg.rfpt

    def field(u):
        return lambda S: plant.f(S, u, p)

    Q_prev = np.zeros(m)  # Q_{−1}
    r_real_prev = np.zeros(m)  # r_real,−1
    r_def_prev = np.zeros(m)  # r_def,−1
    E = np.zeros(m)  # E_0
    acc = dict.fromkeys(
        (
            "sd_max",
            "sd_sq",
            "sq_max",
            "sq_sq",
            "e_max",
            "e_sq",
            "f_max",
            "phi_max",
            "mm_max",
            "demand_max",
        ),
        0.0,
    )
    count = overflow = 0
    diverged, t_div = False, None
    for n in range(cfg.n_cycles):
        t_n = n * tau
        try:
            yN = nominal.derivatives(n)
            # 1. Measure y_0..y_{r−1} at s_n under the held input Q_{n−1}.
            y = output_derivatives(plant, s, Q_prev, p, r - 1)
            # 2. Errors.
            e = yN[:r] - y
            # 3. Kinematic block of order r.
            r_des = yN[r] + c[0] * E
            for j in range(r):
                r_des = r_des + c[j + 1] * e[j]
            # 4. Adaptive deformation.
            over, phi = False, 0.0
            if cfg.adaptive and n >= cfg.start:
                if cfg.law == "rotation":
                    rd, o1 = clip(r_des, D)
                    rr, o2 = clip(r_real_prev, D)
                    rf, o3 = clip(r_def_prev, D)
                    over = o1 or o2 or o3
                    rot = rotate_scalar if m == 1 else rotate_general
                    r_def, phi = rot(rr, rd, rf, cfg.lam, D)
                else:  # rfpt, per component
                    r_def = (r_def_prev + K) * (1.0 + Bf * np.tanh(Af * (r_real_prev - r_des))) - K
            else:
                r_def = r_des.copy()
            # 5. Force from the approximate model.
            A, B = affine_response(plant, s, mp)
            Q = force_need(A, B, r_def)
            # 6. Plant over the cycle under the held Q_n; the nominal alongside.
            s_new = rk4(field(Q), s, tau, cfg.substeps)
            nominal.advance()
            # 7. Realized response.
            if cfg.average:
                y_end = output_derivatives(plant, s_new, Q, p, r - 1)[r - 1]
                y_start = output_derivatives(plant, s, Q, p, r - 1)[r - 1]
                r_real = (y_end - y_start) / tau
            else:
                r_real = output_derivatives(plant, s, Q, p, r)[r]
            e0 = float(np.max(np.abs(e[0])))
            bad = not (
                all(math.isfinite(x) for x in s_new)
                and np.all(np.isfinite(Q))
                and np.all(np.isfinite(r_def))
                and e0 <= cfg.error_limit
            )
            if not bad:
                sd = aug_angle(r_real, r_def, D)
                sq = aug_angle(Q, force_need(A, B, r_real), cfg.D_q)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):
            bad = True
        if bad:
            diverged, t_div = True, t_n
            break
        if t_n >= cfg.t_skip:
            count += 1
            acc["sd_max"] = max(acc["sd_max"], sd)
            acc["sd_sq"] += sd * sd
            acc["sq_max"] = max(acc["sq_max"], sq)
            acc["sq_sq"] += sq * sq
            acc["e_max"] = max(acc["e_max"], e0)
            acc["e_sq"] += e0 * e0
            acc["f_max"] = max(acc["f_max"], float(np.max(np.abs(Q))))
            acc["phi_max"] = max(acc["phi_max"], abs(phi))
            # SPEC §8.1: the mispredicted response and what the task demands (Euclidean norms).
            acc["mm_max"] = max(acc["mm_max"], float(np.linalg.norm(np.atleast_1d(r_real - r_def))))
            acc["demand_max"] = max(acc["demand_max"], float(np.linalg.norm(np.atleast_1d(yN[r]))))
            overflow += int(over)
        # Carry to cycle n + 1.
        E = E + tau * e[0]
        s = s_new
        Q_prev, r_real_prev, r_def_prev = Q, r_real, r_def
    nan = math.nan
    if count:
        out = {
            "sigma_d_max": acc["sd_max"],
            "sigma_d_rms": math.sqrt(acc["sd_sq"] / count),
            "sigma_q_max": acc["sq_max"],
            "sigma_q_rms": math.sqrt(acc["sq_sq"] / count),
            "error_max": acc["e_max"],
            "error_rms": math.sqrt(acc["e_sq"] / count),
            "force_max": acc["f_max"],
            "phi_max": acc["phi_max"],
            "mismatch_max": acc["mm_max"],
            "mismatch_rel": acc["mm_max"] / acc["demand_max"] if acc["demand_max"] > 0 else nan,
        }
    else:
        out = dict.fromkeys(
            (
                "sigma_d_max",
                "sigma_d_rms",
                "sigma_q_max",
                "sigma_q_rms",
                "error_max",
                "error_rms",
                "force_max",
                "phi_max",
                "mismatch_max",
                "mismatch_rel",
            ),
            nan,
        )
    out.update(overflow=overflow, diverged=diverged, t_diverged=t_div)
    return out


def floor_overrides(overrides: dict) -> dict:
    """SPEC §8: the same configuration with every plant parameter at the model's value and
    the plant-only parameters at 0."""
    cfg = build_config(overrides)
    out = {k: v for k, v in overrides.items() if not k.startswith("plant.") or k == "plant.type"}
    for k in cfg.p:
        out[f"plant.{k}"] = cfg.mp.get(k, 0.0)
    return out


def simulate(overrides: dict | None = None, ratios: bool = False) -> dict:
    """Run one configuration given as dotted SPEC keys; return the summary dict.

    With ``ratios=True`` the floor run of SPEC §8 is run too, and sigma_d_ratio and
    sigma_q_ratio are added (NaN where the floor run diverges).
    """
    overrides = dict(overrides or {})
    out = run(build_config(overrides))
    if ratios:
        floor = run(build_config(floor_overrides(overrides)))
        if floor["diverged"]:
            out["sigma_d_ratio"] = out["sigma_q_ratio"] = math.nan
        else:
            out["sigma_d_ratio"] = out["sigma_d_max"] / floor["sigma_d_max"]
            out["sigma_q_ratio"] = out["sigma_q_max"] / floor["sigma_q_max"]
    return out


# ======================================================================================
# Self-tests and the SPEC check tables
# ======================================================================================


def self_test() -> float:
    """Cross-checks of the derived machinery; returns the worst relative deviation.

    - two_mass: Lie chain (Taylor mode) vs the hand-derived chain, model Q̂ vs SPEC §3's
      closed form, and affinity of y^(r) in u;
    - arm2: y^(2) from the Lie chain equals f's accelerations; Q̂ inverts them;
    - vdp: the Taylor-mode chain vs the hand-derived x'', x''', x'''';
    - approach: derivatives against a Taylor-mode chain of e^{−z}·P_r(z);
    - the general rotation equals the scalar form for m = 1 and maps u onto w at α = φ.
    """
    worst = 0.0

    def rel(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))

    tm = PLANTS["two_mass"]
    for pv, s, Q in (
        ({"b1": 0.3, "b2": 0.2}, [0.2512, 0.1501, 0.03, -0.02], 5.0),
        (
            {"b1": 0.7, "b2": 0.1, "kc": 1e4, "k6": 0.0, "eps": 1e-3, "m2": 1.3},
            [0.2003, 0.1001, 0.01, 0.02],
            2.0,
        ),
        ({"kc": 300.0}, [0.199, 0.1005, 0.3, -0.1], -3.0),
    ):
        p = {**tm.defaults(), **pv}
        y = output_derivatives(tm, s, [Q], p, 4)[:, 0]
        # hand-derived chain (the independent reference's closed form)
        q1, q2, v1, v2 = s
        d = v1 - v2
        dl = Jet([q1 - q2 - p["l1"], 1.0, 0.0])
        Fj = tm.spring1(dl, p)
        F, F1, F2 = Fj.c[0], Fj.c[1], 2.0 * Fj.c[2]
        f = F + p["b1"] * d
        a1 = (Q - f) / p["m1"]
        a2 = (f - p["k2"] * (q2 - p["l2"]) - p["b2"] * v2) / p["m2"]
        dd = a1 - a2
        fd = F1 * d + p["b1"] * dd
        j1 = -fd / p["m1"]
        j2 = (fd - p["k2"] * v2 - p["b2"] * a2) / p["m2"]
        fdd = F2 * d * d + F1 * dd + p["b1"] * (j1 - j2)
        s4 = (fdd - p["k2"] * a2 - p["b2"] * j2) / p["m2"]
        worst = max(worst, rel(y, [q2, v2, a2, j2, s4]))
        mp = {k: p[k] for k in tm.model_keys()}
        A, B = affine_response(tm, s, mp)
        rr = 123.0
        q2dd = (F - mp["k2"] * (q2 - mp["l2"])) / mp["m2"]
        closed = F + mp["m1"] * (q2dd + (mp["m2"] * rr - F2 * d * d + mp["k2"] * q2dd) / F1)
        worst = max(worst, rel(force_need(A, B, np.array([rr])), [closed]))
        y2 = output_derivatives(tm, s, [2.0 * 7.0], mp, 4)[4]
        worst = max(worst, rel(y2, A + B @ [14.0]))
    ar = PLANTS["arm2"]
    p = {**ar.defaults(), "b1": 0.2, "m2": 1.5}
    s, u = [0.3, 1.1, -0.4, 0.7], [3.0, -2.0]
    y = output_derivatives(ar, s, u, p, 2)
    worst = max(worst, rel(y[2], ar.f(s, u, p)[2:]))
    A, B = affine_response(ar, s, p)
    worst = max(worst, rel(force_need(A, B, y[2]), u))
    # vdp chain vs hand-derived
    vd = VdpNominal(VDP_DEFAULTS, 0.0, 1, 4, 1e-3, 4)
    vd.state = [0.013, -0.4]
    d = vd.derivatives(0)[:, 0]
    k = vd.k
    x, v = vd.state
    g = x * x - k["a"] ** 2
    x2 = -(k["mu"] * g * v + k["k"] * x) / k["m"]
    x3 = -(2 * k["mu"] * x * v * v + k["mu"] * g * x2 + k["k"] * v) / k["m"]
    x4 = -(2 * k["mu"] * v**3 + 6 * k["mu"] * x * v * x2 + k["mu"] * g * x3 + k["k"] * x2) / k["m"]
    worst = max(worst, rel(d, [x, v, x2, x3, x4]))
    # approach vs a Taylor-mode expansion in t at t_n
    ap = ApproachNominal({"start": 140.0, "target": 100.0, "tau": 30.0}, 1, 3, 1.0)
    d = ap.derivatives(17)[:, 0]
    tj = Jet([17.0, 1.0, 0.0, 0.0])
    z = tj / 30.0
    # e^{−z} as a jet via the exp recurrence: e' = −z' e
    e0 = math.exp(-17.0 / 30.0)
    ec = [e0]
    for kk in range(1, 4):
        ec.append(sum(jj * (-z.c[jj]) * ec[kk - jj] for jj in range(1, kk + 1)) / kk)
    P = 1.0 + z + z * z / 2.0 + z * z * z / 6.0
    yj = 100.0 + 40.0 * (Jet(ec) * P)
    worst = max(worst, rel(d, [math.factorial(j) * yj.c[j] for j in range(4)]))
    # rotation: general == scalar for m = 1; maps u to w at λ = 1
    for a, b, zz in ((123.0, 456.0, -77.0), (-3000.0, 2500.0, 9000.0), (5.0, 5.0 + 1e-9, 1.0)):
        g1, ph1 = rotate_general(np.array([a]), np.array([b]), np.array([zz]), 0.5, 1e4)
        g2, ph2 = rotate_scalar(np.array([a]), np.array([b]), np.array([zz]), 0.5, 1e4)
        # absolute: r_def relative to D, φ in rad (the scalar form's arcsin difference
        # cancels for nearly equal inputs, so a relative test of φ would be unfair to it)
        worst = max(worst, abs(g1[0] - g2[0]) / 1e4, abs(abs(ph2) - ph1))
    a, b = np.array([30.0, -20.0]), np.array([35.0, 12.0])
    g1, _ = rotate_general(a, b, a.copy(), 1.0, 100.0)
    worst = max(worst, rel(g1, b))
    return worst


SPEC6 = [
    (
        {"plant.m2": 1.5, "simulation.t_end": 3.0},
        (2.607012e-3, 2.607036e-4, 1.093217e-5, 5.182553, 1.167289e-3),
    ),
    (
        {"plant.m2": 1.5, "controller.adaptive": False, "simulation.t_end": 3.0},
        (2.572867e-3, 2.572891e-4, 4.124850e-5, 5.179905, 0.0),
    ),
    (
        {"plant.b1": 0.3, "plant.b2": 0.2, "simulation.t_end": 3.0},
        (1.918186e-4, 1.918210e-5, 1.433695e-5, 6.102602, 1.959373e-2),
    ),
]
SPEC75 = [
    (
        {"plant.type": "duffing", "plant.k3": 15.0, "simulation.t_end": 5.0},
        (5.001525e-02, 5.000837e-03, 1.585522e-04, 1.500161e01, 1.042092e-04),
    ),
    (
        {
            "plant.type": "duffing",
            "plant.k3": 15.0,
            "controller.law": "rfpt",
            "simulation.t_end": 5.0,
        },
        (5.001526e-02, 5.000837e-03, 1.585362e-04, 1.500161e01, 0.0),
    ),
    (
        {"plant.type": "arm2", "plant.m2": 1.5, "simulation.t_end": 3.0},
        (6.406027e-02, 4.150497e-03, 9.754354e-05, 4.233297e01, 1.248501e-02),
    ),
    (
        {"plant.type": "bergman", "plant.p3": 2.5175e-5, "simulation.t_end": 300},
        (2.315825e-03, 5.334493e-04, 1.452513e-01, 1.437671e04, 1.529616e-04),
    ),
    (
        {"plant.type": "bergman", "initial.M": 3.0, "model.w": 0.0, "simulation.t_end": 300},
        (1.380444e-02, 2.349912e-03, 2.254044e01, 1.935165e04, 1.508519e-02),
    ),
    (
        {"plant.m2": 1.5, "controller.law": "rfpt", "simulation.t_end": 3.0},
        (2.607025e-03, 2.607048e-04, 1.093390e-05, 5.182552e00, 0.0),
    ),
]
CHECK_KEYS = ("sigma_d_max", "sigma_q_max", "error_max", "force_max", "phi_max")
CHECK_RTOL = 1.0e-6


def check(verbose: bool = True) -> bool:
    ok = True
    worst = self_test()
    if verbose:
        print(f"self-test (derived vs hand-derived forms): worst rel {worst:.2e}")
    ok &= worst < 1e-10
    for title, table in (("SPEC §6", SPEC6), ("SPEC §7.5", SPEC75)):
        if verbose:
            print(f"\n{title}")
        for ov, expected in table:
            t0 = time.perf_counter()
            out = simulate(ov)
            dt = time.perf_counter() - t0
            label = ", ".join(f"{k} {v}" for k, v in ov.items())
            if verbose:
                flags = f"diverged {out['diverged']}, overflow {out['overflow']}"
                print(f"  {label}   ({dt:.2f} s; {flags})")
            for key, ref in zip(CHECK_KEYS, expected):
                got = out[key]
                if ref == 0.0:
                    dev = abs(got)
                    good = got == 0.0
                else:
                    dev = abs(got - ref) / abs(ref)
                    good = dev <= CHECK_RTOL
                ok &= good
                if verbose:
                    mark = "" if good else "  <-- FAIL"
                    print(f"    {key:12s} {got:.9e}  SPEC {ref:.6e}  rel {dev:.1e}{mark}")
            ok &= not out["diverged"] and out["overflow"] == 0
    if verbose:
        print("\ncheck:", "pass" if ok else "FAIL")
    return ok


if __name__ == "__main__":
    sys.exit(0 if check() else 1)
