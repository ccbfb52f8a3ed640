"""Plain-NumPy reference implementation of the fpijax closed loop (SPEC §1–§4).

This is an independent second implementation, written from ``shared/SPEC.md`` alone, to
check and to time the JAX package against. It imports nothing from ``fpijax`` and no JAX.

Two forms compute the same numbers:

- :func:`simulate_loop` – one grid point after another, a Python loop over the control cycles
  with scalar ``float`` math (the way the method is usually prototyped);
- :func:`simulate_vectorized` – NumPy arrays over the grid points, a Python loop over cycles.

Both share the hand-derived closed forms below (spring force and its Δ-derivatives, the
output derivative chain of q2 under a held force, the van der Pol Lie derivatives, the
model's force need Q̂); only the array/scalar primitives differ (``_SCALAR`` vs ``_ARRAY``).

Units are SI throughout: m, kg, s, N; angles in rad.

Run as a script::

    python benchmarks/numpy_reference.py --points 8 --t-end 1.0     # prints one JSON object
    python benchmarks/numpy_reference.py --check                    # SPEC §6 check values

Choices where SPEC is silent (documented here once, shared by both forms):

- ``overflow`` counts the cycles in which one of the rotation's inputs (r_des,n, r_real,n−1,
  r_def,n−1) had to be clipped to (1 − 1e-12)·D. The metric angles clip their arguments the
  same way (so they stay finite) but do not count: the count is about the adaptive law.
- Like every other summary, ``overflow`` covers only the cycles with t_n ≥ t_skip that came
  before a divergence.
- A cycle whose arithmetic fails outright (a non-finite e0 included) counts as diverging.
- With no cycle to summarise (divergence at the first cycle), the max/rms summaries are NaN.
- Newton for the initial elongation stops when the step is ≤ 1e-15·|Δ1| (at most 100 steps).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from types import SimpleNamespace

import numpy as np

# --------------------------------------------------------------------------------------
# Parameters and defaults (SPEC §1–§3)
# --------------------------------------------------------------------------------------

#: Plant keys of SPEC §1 and their ``paper`` preset values (kg, N/m, N/m⁶, m, N·s/m).
PAPER_PLANT: dict[str, float] = {
    "m1": 1.0,
    "m2": 1.0,
    "k1": 100.0,
    "k2": 100.0,
    "kc": 100.0,
    "k6": 1.0e12,
    "eps": 1.0e-4,
    "l1": 0.1,
    "l2": 0.1,
    "b1": 0.0,
    "b2": 0.0,
}
PLANT_KEYS: tuple[str, ...] = tuple(PAPER_PLANT)
#: The approximate model has the plant's keys without the friction terms.
MODEL_KEYS: tuple[str, ...] = tuple(k for k in PLANT_KEYS if k not in ("b1", "b2"))

#: Every non-plant setting, spelled as the SPEC's YAML keys, with the SPEC defaults.
DEFAULT_SETTINGS: dict[str, object] = {
    "simulation.dt": 1.0e-3,  # control cycle τ (s)
    "simulation.substeps": 4,  # RK4 substeps per cycle, plant and nominal alike
    "simulation.error_limit": 1.0,  # |e0| (m) beyond which a run diverges
    "simulation.t_skip": 0.0,  # summaries cover t_n >= t_skip (s)
    "controller.Lambda": 20.0,  # common Λ (1/s), or a list of five
    "controller.lam": 0.5,  # λ, fraction of the rotation angle applied per cycle
    "controller.D": 1.0e4,  # augmentation norm for q2'''' signals (m/s⁴)
    "controller.D_q": 1.0e3,  # augmentation norm for forces (N)
    "controller.start": 1,  # first adaptive cycle
    "controller.response": "average",  # "average" (cycle average) or "start"
    "nominal.m": 5.0,  # van der Pol mass (kg)
    "nominal.k": 500.0,  # stiffness (N/m)
    "nominal.a": 0.01,  # amplitude parameter (m)
    "nominal.mu": 1.0e5,  # damping parameter (N·s/m³)
    "nominal.x0": 1.0e-4,  # x(0) (m)
    "nominal.v0": 0.0,  # x'(0) (m/s)
    "nominal.shift": 0.05,  # q2N = l2 + shift + x (m)
}

SUMMARY_KEYS: tuple[str, ...] = (
    "sigma_d_max",
    "sigma_d_rms",
    "sigma_q_max",
    "sigma_q_rms",
    "error_max",
    "error_rms",
    "force_max",
    "phi_max",
    "overflow",
    "diverged",
    "t_diverged",
)

#: Relative margin of the norm clip, SPEC §3 step 4.
CLIP = 1.0 - 1.0e-12
#: Newton tolerance (relative step) for the initial spring-1 elongation.
NEWTON_RTOL = 1.0e-15
NEWTON_MAXITER = 100


def _settings(overrides: dict | None) -> SimpleNamespace:
    """Merge SPEC defaults with ``overrides`` (SPEC keys) into a flat namespace."""
    merged = dict(DEFAULT_SETTINGS)
    model = dict((k, PAPER_PLANT[k]) for k in MODEL_KEYS)
    for key, value in (overrides or {}).items():
        if key.startswith("model."):
            name = key.split(".", 1)[1]
            if name not in MODEL_KEYS:
                raise ValueError(f"{key}: the model form is frictionless, no such key")
            model[name] = float(value)
        elif key in merged:
            merged[key] = value
        else:
            raise ValueError(f"unknown setting {key!r}")
    lam = merged["controller.Lambda"]
    lambdas = [float(lam)] * 5 if np.isscalar(lam) else [float(v) for v in lam]
    if len(lambdas) != 5:
        raise ValueError("controller.Lambda must be one value or a list of five")
    if merged["controller.response"] not in ("average", "start"):
        raise ValueError("controller.response must be 'average' or 'start'")
    return SimpleNamespace(
        dt=float(merged["simulation.dt"]),
        substeps=int(merged["simulation.substeps"]),
        error_limit=float(merged["simulation.error_limit"]),
        t_skip=float(merged["simulation.t_skip"]),
        c=kinematic_coefficients(lambdas),
        lam=float(merged["controller.lam"]),
        D=float(merged["controller.D"]),
        D_q=float(merged["controller.D_q"]),
        start=int(merged["controller.start"]),
        average=merged["controller.response"] == "average",
        nominal=SimpleNamespace(
            **{k.split(".", 1)[1]: float(merged[k]) for k in merged if k.startswith("nominal.")}
        ),
        model=SimpleNamespace(**model),
    )


def kinematic_coefficients(lambdas) -> tuple[float, float, float, float, float]:
    """(c4, c3, c2, c1, c0) of s⁵ + c4 s⁴ + … + c0 = Π (s + Λ_i), SPEC §3 step 3.

    Why: ξ1 = E, ξ_{i+1} = ξ_i' + Λ_i ξ_i and ξ5' = −Λ5 ξ5 make the integrated error obey
    this characteristic polynomial, so every error level decays with the rates Λ_i (1/s).
    """
    poly = [1.0]
    for lam in lambdas:  # multiply by (s + Λ): coefficients highest power first
        poly = [a + lam * b for a, b in zip(poly + [0.0], [0.0] + poly, strict=True)]
    return tuple(poly[1:])  # type: ignore[return-value]


def _plant_arrays(plant: dict) -> tuple[dict[str, np.ndarray], int]:
    """Fill missing plant keys with the paper defaults and broadcast to P points."""
    unknown = set(plant) - set(PLANT_KEYS)
    if unknown:
        raise ValueError(f"unknown plant keys {sorted(unknown)}")
    arrays = {k: np.atleast_1d(np.asarray(v, dtype=np.float64)) for k, v in plant.items()}
    sizes = {a.shape for a in arrays.values()}
    if any(len(s) != 1 for s in sizes) or len(sizes) > 1:
        raise ValueError("plant arrays must be 1-D and of equal length")
    P = next(iter(sizes))[0] if sizes else 1  # an empty dict means one default point
    full = {k: arrays.get(k, np.full(P, PAPER_PLANT[k])) for k in PLANT_KEYS}
    return full, P


# --------------------------------------------------------------------------------------
# Primitives: the only place where the scalar and the array forms differ
# --------------------------------------------------------------------------------------


def _smooth_min_scalar(delta: float, eps: float) -> tuple[float, float, float]:
    """σ(Δ) = ½(Δ − √(Δ²+ε²)), σ'(Δ), σ''(Δ) for a Python float Δ (m)."""
    R = math.sqrt(delta * delta + eps * eps)
    if delta >= 0.0:
        # Δ − R cancels here (σ ≈ −ε²/4Δ ≈ −5e-8 m when biased); use the conjugate forms.
        s0 = -0.5 * eps * eps / (delta + R)
        s1 = 0.5 * eps * eps / (R * (R + delta))
    else:
        s0 = 0.5 * (delta - R)
        s1 = 0.5 * (1.0 - delta / R)
    s2 = -0.5 * eps * eps / (R * R * R)
    return s0, s1, s2


def _smooth_min_array(delta: np.ndarray, eps: np.ndarray):
    """Array twin of :func:`_smooth_min_scalar` (both branches evaluated, one kept)."""
    R = np.sqrt(delta * delta + eps * eps)
    pos = delta >= 0.0
    s0 = np.where(pos, -0.5 * eps * eps / (delta + R), 0.5 * (delta - R))
    s1 = np.where(pos, 0.5 * eps * eps / (R * (R + delta)), 0.5 * (1.0 - delta / R))
    s2 = -0.5 * eps * eps / (R * R * R)
    return s0, s1, s2


def _clip_scalar(x: float, D: float) -> tuple[float, bool]:
    """Clip |x| to (1 − 1e-12)·D where |x| ≥ D; return (x, clipped)."""
    if abs(x) >= D:
        return math.copysign(CLIP * D, x), True
    return x, False


def _clip_array(x: np.ndarray, D: float):
    over = np.abs(x) >= D
    return np.where(over, np.copysign(CLIP * D, x), x), over


_SCALAR = SimpleNamespace(
    smooth_min=_smooth_min_scalar,
    clip=_clip_scalar,
    sqrt=math.sqrt,
    sin=math.sin,
    asin=math.asin,
    atan2=math.atan2,
    hypot=math.hypot,
)
_ARRAY = SimpleNamespace(
    smooth_min=_smooth_min_array,
    clip=_clip_array,
    sqrt=np.sqrt,
    sin=np.sin,
    asin=np.arcsin,
    atan2=np.arctan2,
    hypot=np.hypot,
)


# --------------------------------------------------------------------------------------
# Hand-derived closed forms (shared by both forms; plain arithmetic on floats or arrays)
# --------------------------------------------------------------------------------------


def spring1(delta, p, ops=_SCALAR):
    """F1(Δ) (N) and its Δ-derivatives F1' (N/m), F1'' (N/m²) for spring 1, SPEC §1.

    With σ = ½(Δ − R), R = √(Δ²+ε²):  σ' = ½(1 − Δ/R),  σ'' = −½ε²/R³, and

        F1   = k1 Δ + (kc − k1) σ − k6 σ⁶
        F1'  = k1 + (kc − k1) σ' − 6 k6 σ⁵ σ'
        F1'' = (kc − k1) σ'' − k6 (30 σ⁴ σ'² + 6 σ⁵ σ'')

    Powers are written as products: Python's float ``**`` raises on overflow, ``*`` does not.
    """
    s0, s1, s2 = ops.smooth_min(delta, p.eps)
    s02 = s0 * s0
    s04 = s02 * s02
    s05 = s04 * s0
    dk = p.kc - p.k1
    F = p.k1 * delta + dk * s0 - p.k6 * (s04 * s02)
    F1 = p.k1 + dk * s1 - 6.0 * p.k6 * s05 * s1
    F2 = dk * s2 - p.k6 * (30.0 * s04 * s1 * s1 + 6.0 * s05 * s2)
    return F, F1, F2


def spring1_third(delta, p):
    """F1''' (N/m³), scalar only: needed by nothing in the loop (q2'''' under a held force
    involves F1'' at most), kept to check the chain rule in ``--check``.

        σ''' = 3/2 ε² Δ / R⁵
        F1''' = (kc − k1) σ''' − k6 (120 σ³ σ'³ + 90 σ⁴ σ' σ'' + 6 σ⁵ σ''')
    """
    s0, s1, s2 = _smooth_min_scalar(delta, p.eps)
    R = math.sqrt(delta * delta + p.eps * p.eps)
    s3 = 1.5 * p.eps * p.eps * delta / (R * R * R * R * R)
    return (p.kc - p.k1) * s3 - p.k6 * (
        120.0 * s0**3 * s1**3 + 90.0 * s0**4 * s1 * s2 + 6.0 * s0**5 * s3
    )


def spring1_force(delta, p, ops=_SCALAR):
    """F1(Δ) (N) alone, for the RK4 right-hand side."""
    s0 = ops.smooth_min(delta, p.eps)[0]
    s02 = s0 * s0
    return p.k1 * delta + (p.kc - p.k1) * s0 - p.k6 * (s02 * s02 * s02)


def plant_accelerations(q1, q2, v1, v2, Q, p, ops=_SCALAR):
    """(q1'', q2'') in m/s² of the exact plant with friction, SPEC §1.

    The link force on m2 is f = F1(Δ1) + b1 Δ1' (N), Δ1 = q1 − q2 − l1, Δ1' = v1 − v2.
    """
    f = spring1_force(q1 - q2 - p.l1, p, ops) + p.b1 * (v1 - v2)
    a1 = (Q - f) / p.m1
    a2 = (f - p.k2 * (q2 - p.l2) - p.b2 * v2) / p.m2
    return a1, a2


def output_derivatives(q1, q2, v1, v2, Q, p, ops=_SCALAR):
    """y0..y4 = q2, q2', q2'', q2''', q2'''' (m, m/s, …, m/s⁴) at state s under a held Q.

    Exact Lie derivatives of the plant's vector field (Q' = 0). With d = Δ1' and the link
    force f = F1 + b1 d:

        q1'' = (Q − f)/m1,  q2'' = (f − k2 Δ2 − b2 v2)/m2,   d' = q1'' − q2''
        f'   = F1' d + b1 d'                     (d' holds Q: y3 depends on Q when b1 > 0)
        q1''' = −f'/m1,     q2''' = (f' − k2 v2 − b2 q2'')/m2,  d'' = q1''' − q2'''
        f''  = F1'' d² + F1' d' + b1 d''
        q2'''' = (f'' − k2 q2'' − b2 q2''')/m2
    """
    d = v1 - v2
    F, F1, F2 = spring1(q1 - q2 - p.l1, p, ops)
    f = F + p.b1 * d
    a1 = (Q - f) / p.m1
    a2 = (f - p.k2 * (q2 - p.l2) - p.b2 * v2) / p.m2
    dd = a1 - a2
    fd = F1 * d + p.b1 * dd
    j1 = -fd / p.m1
    j2 = (fd - p.k2 * v2 - p.b2 * a2) / p.m2
    ddd = j1 - j2
    fdd = F2 * d * d + F1 * dd + p.b1 * ddd
    s2 = (fdd - p.k2 * a2 - p.b2 * j2) / p.m2
    return q2, v2, a2, j2, s2


def output_third(q1, q2, v1, v2, Q, p, ops=_SCALAR):
    """y3 = q2''' (m/s³) alone: the realized-response difference quotient needs only it."""
    d = v1 - v2
    F, F1, _ = spring1(q1 - q2 - p.l1, p, ops)
    f = F + p.b1 * d
    a1 = (Q - f) / p.m1
    a2 = (f - p.k2 * (q2 - p.l2) - p.b2 * v2) / p.m2
    fd = F1 * d + p.b1 * (a1 - a2)
    return (fd - p.k2 * v2 - p.b2 * a2) / p.m2


def force_need(q1, q2, v1, v2, r, mp, ops=_SCALAR):
    """Q̂(s, r) (N): the force for which the frictionless model's q2'''' at s equals r (m/s⁴).

    Model: m2 q2'''' = F1'' d² + F1' (q1'' − q2'') − k2 q2'' with q1'' = (Q − F1)/m1, so

        Q̂ = F1 + m1·( q2'' + (m2·r − F1''·d² + k2·q2'') / F1' ),  q2'' = (F1 − F2)/m2.
    """
    d = v1 - v2
    F, F1, F2 = spring1(q1 - q2 - mp.l1, mp, ops)
    q2dd = (F - mp.k2 * (q2 - mp.l2)) / mp.m2
    return F + mp.m1 * (q2dd + (mp.m2 * r - F2 * d * d + mp.k2 * q2dd) / F1)


def vdp_acceleration(x, v, nom):
    """x'' (m/s²) of m x'' + μ (x² − a²) x' + k x = 0."""
    return -(nom.mu * (x * x - nom.a * nom.a) * v + nom.k * x) / nom.m


def vdp_derivatives(x, v, nom):
    """x, x', x'', x''', x'''' (m … m/s⁴): Lie derivatives of the van der Pol field, SPEC §2.

    m x''   = −μ (x² − a²) x' − k x
    m x'''  = −2μ x x'² − μ (x² − a²) x'' − k x'
    m x'''' = −2μ x'³ − 6μ x x' x'' − μ (x² − a²) x''' − k x''
    """
    g = x * x - nom.a * nom.a
    x2 = -(nom.mu * g * v + nom.k * x) / nom.m
    x3 = -(2.0 * nom.mu * x * v * v + nom.mu * g * x2 + nom.k * v) / nom.m
    x4 = (
        -(2.0 * nom.mu * v * v * v + 6.0 * nom.mu * x * v * x2 + nom.mu * g * x3 + nom.k * x2)
        / nom.m
    )
    return x, v, x2, x3, x4


def rk4_plant(q1, q2, v1, v2, Q, p, tau, substeps, ops=_SCALAR):
    """Integrate the plant over one cycle τ (s) under the held force Q (N): classic RK4."""
    h = tau / substeps
    for _ in range(substeps):
        a1, a2 = plant_accelerations(q1, q2, v1, v2, Q, p, ops)
        k1 = (v1, v2, a1, a2)
        s = (q1 + 0.5 * h * k1[0], q2 + 0.5 * h * k1[1], v1 + 0.5 * h * a1, v2 + 0.5 * h * a2)
        a1, a2 = plant_accelerations(*s, Q, p, ops)
        k2 = (s[2], s[3], a1, a2)
        s = (q1 + 0.5 * h * k2[0], q2 + 0.5 * h * k2[1], v1 + 0.5 * h * a1, v2 + 0.5 * h * a2)
        a1, a2 = plant_accelerations(*s, Q, p, ops)
        k3 = (s[2], s[3], a1, a2)
        s = (q1 + h * k3[0], q2 + h * k3[1], v1 + h * a1, v2 + h * a2)
        a1, a2 = plant_accelerations(*s, Q, p, ops)
        k4 = (s[2], s[3], a1, a2)
        q1 = q1 + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        q2 = q2 + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        v1 = v1 + h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        v2 = v2 + h / 6.0 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
    return q1, q2, v1, v2


def rk4_vdp(x, v, nom, tau, substeps):
    """Integrate the van der Pol oscillator over one cycle τ (s): RK4, same substeps."""
    h = tau / substeps
    for _ in range(substeps):
        a1 = vdp_acceleration(x, v, nom)
        xa, va = x + 0.5 * h * v, v + 0.5 * h * a1
        a2 = vdp_acceleration(xa, va, nom)
        xb, vb = x + 0.5 * h * va, v + 0.5 * h * a2
        a3 = vdp_acceleration(xb, vb, nom)
        xc, vc = x + h * vb, v + h * a3
        a4 = vdp_acceleration(xc, vc, nom)
        x = x + h / 6.0 * (v + 2.0 * va + 2.0 * vb + vc)
        v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return x, v


def augmented_angle(a, b, D, ops=_SCALAR):
    """∠_D(a, b) = 2·atan2(|â − b̂|, |â + b̂|) (rad), â = [a, √(D² − a²)]/D, SPEC §4.

    The fictitious components' difference √(D²−a²) − √(D²−b²) is rewritten as
    (b − a)(b + a)/(√(D²−a²) + √(D²−b²)) so that tiny angles keep their digits.
    """
    a = ops.clip(a, D)[0]
    b = ops.clip(b, D)[0]
    ca = ops.sqrt((D - a) * (D + a))
    cb = ops.sqrt((D - b) * (D + b))
    diff = ops.hypot(a - b, (b - a) * (b + a) / (ca + cb))
    summ = ops.hypot(a + b, ca + cb)
    return 2.0 * ops.atan2(diff, summ)


def initial_state(p, nom, ops=_SCALAR):
    """(q1, q2, v1, v2) on the nominal trajectory at t = 0, SPEC §1 "Initial state".

    Δ1* solves F1(Δ1*) = F2(q2 − l2) by Newton's method started from F2/k1, per point.
    """
    q2 = p.l2 + nom.shift + nom.x0
    target = p.k2 * (q2 - p.l2)
    delta = target / p.k1
    if ops is _SCALAR:
        for _ in range(NEWTON_MAXITER):
            F, F1, _ = spring1(delta, p, ops)
            step = (F - target) / F1
            delta = delta - step
            if abs(step) <= NEWTON_RTOL * abs(delta):
                break
    else:
        active = np.ones(np.shape(delta), dtype=bool)
        for _ in range(NEWTON_MAXITER):
            F, F1, _ = spring1(delta, p, ops)
            step = np.where(active, (F - target) / F1, 0.0)
            delta = delta - step
            active &= ~(np.abs(step) <= NEWTON_RTOL * np.abs(delta))
            if not active.any():
                break
    q1 = q2 + p.l1 + delta
    return q1, q2, nom.v0 + 0.0 * q2, nom.v0 + 0.0 * q2


# --------------------------------------------------------------------------------------
# The closed loop
# --------------------------------------------------------------------------------------


def _finish(acc: dict, count, P: int) -> dict[str, np.ndarray]:
    """Turn running sums/maxima into the SPEC §4 summaries (NaN where no cycle counted)."""
    count = np.asarray(count, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        empty = count == 0
        out = {
            "sigma_d_max": np.where(empty, np.nan, acc["sd_max"]),
            "sigma_d_rms": np.where(empty, np.nan, np.sqrt(acc["sd_sq"] / count)),
            "sigma_q_max": np.where(empty, np.nan, acc["sq_max"]),
            "sigma_q_rms": np.where(empty, np.nan, np.sqrt(acc["sq_sq"] / count)),
            "error_max": np.where(empty, np.nan, acc["e_max"]),
            "error_rms": np.where(empty, np.nan, np.sqrt(acc["e_sq"] / count)),
            "force_max": np.where(empty, np.nan, acc["f_max"]),
            "phi_max": np.where(empty, np.nan, acc["phi_max"]),
        }
    out = {k: np.asarray(v, dtype=np.float64).reshape(P) for k, v in out.items()}
    out["overflow"] = np.asarray(acc["overflow"], dtype=np.int64).reshape(P)
    out["diverged"] = np.asarray(acc["diverged"], dtype=bool).reshape(P)
    out["t_diverged"] = np.asarray(acc["t_diverged"], dtype=np.float64).reshape(P)
    return out


def _run_point_loop(p, cfg, n_cycles: int, adaptive: bool) -> dict:
    """One grid point, scalar floats, SPEC §3 steps 1–7 in order for n = 0..N−1."""
    nom, mp, c4, c3, c2, c1, c0 = cfg.nominal, cfg.model, *cfg.c
    tau, D, lam = cfg.dt, cfg.D, cfg.lam
    q1, q2, v1, v2 = initial_state(p, nom)
    x, v = nom.x0, nom.v0
    Q_prev = 0.0  # Q_{−1} = 0
    E = 0.0  # E_0 = 0
    r_real_prev = r_def_prev = 0.0  # r_real,−1 = r_def,−1 = 0
    acc = dict.fromkeys(("sd_max", "sd_sq", "sq_max", "sq_sq", "e_max", "e_sq"), 0.0)
    acc.update(f_max=0.0, phi_max=0.0, overflow=0, diverged=False, t_diverged=math.nan)
    count = 0
    for n in range(n_cycles):
        t_n = n * tau
        try:
            # 1. Measure y0..y3 at s_n with the force currently applied, Q_{n−1}.
            y0, y1, y2, y3, _ = output_derivatives(q1, q2, v1, v2, Q_prev, p)
            # 2. Errors against the nominal (Lie derivatives at the integrated state).
            n0, n1, n2, n3, n4 = vdp_derivatives(x, v, nom)
            e0 = p.l2 + nom.shift + n0 - y0
            e1, e2, e3 = n1 - y1, n2 - y2, n3 - y3
            # 3. Kinematic block: the desired q2''''.
            r_des = n4 + c4 * e3 + c3 * e2 + c2 * e1 + c1 * e0 + c0 * E
            # 4. Rotational adaptive deformation (scalar form of the rotation).
            over = False
            if adaptive and n >= cfg.start:
                rd, o1 = _clip_scalar(r_des, D)
                rr, o2 = _clip_scalar(r_real_prev, D)
                rf, o3 = _clip_scalar(r_def_prev, D)
                over = o1 or o2 or o3
                phi = math.asin(rd / D) - math.asin(rr / D)
                r_def = D * math.sin(math.asin(rf / D) + lam * phi)
            else:
                phi = 0.0
                r_def = r_des
            # 5. Force from the approximate model.
            Q = force_need(q1, q2, v1, v2, r_def, mp)
            # 6. Plant over the cycle under the held Q_n; the nominal alongside.
            s_new = rk4_plant(q1, q2, v1, v2, Q, p, tau, cfg.substeps)
            x_new, v_new = rk4_vdp(x, v, nom, tau, cfg.substeps)
            # 7. Realized response: cycle average of q2'''' (or the start value).
            if cfg.average:
                y3_end = output_third(*s_new, Q, p)
                r_real = (y3_end - output_third(q1, q2, v1, v2, Q, p)) / tau
            else:
                r_real = output_derivatives(q1, q2, v1, v2, Q, p)[4]
            finite = all(math.isfinite(z) for z in (*s_new, Q, r_def))
            diverged = not finite or not abs(e0) <= cfg.error_limit
            if not diverged:
                sd = augmented_angle(r_real, r_def, D)
                sq = augmented_angle(Q, force_need(q1, q2, v1, v2, r_real, mp), cfg.D_q)
        except (ArithmeticError, ValueError):
            diverged = True
        if diverged:  # the summaries cover the cycles before this one
            acc["diverged"], acc["t_diverged"] = True, t_n
            break
        if t_n >= cfg.t_skip:
            count += 1
            acc["sd_max"] = max(acc["sd_max"], sd)
            acc["sd_sq"] += sd * sd
            acc["sq_max"] = max(acc["sq_max"], sq)
            acc["sq_sq"] += sq * sq
            acc["e_max"] = max(acc["e_max"], abs(e0))
            acc["e_sq"] += e0 * e0
            acc["f_max"] = max(acc["f_max"], abs(Q))
            acc["phi_max"] = max(acc["phi_max"], abs(phi))
            acc["overflow"] += int(over)
        # Carry to cycle n+1.
        E = E + tau * e0
        q1, q2, v1, v2 = s_new
        x, v = x_new, v_new
        Q_prev, r_real_prev, r_def_prev = Q, r_real, r_def
    acc["count"] = count
    return acc


def simulate_loop(
    plant: dict[str, np.ndarray],
    t_end: float,
    adaptive: bool = True,
    *,
    settings: dict | None = None,
) -> dict[str, np.ndarray]:
    """Simulate every grid point one after another with scalar Python math.

    Parameters
    ----------
    plant : mapping of SPEC §1 plant keys (m1, m2 kg; k1, k2, kc N/m; k6 N/m⁶; eps, l1, l2 m;
        b1, b2 N·s/m) to 1-D float arrays of one length P; missing keys take the ``paper``
        preset. The controller's model stays at the preset (frictionless).
    t_end : simulated time (s); N = round(t_end/dt) control cycles.
    adaptive : apply the rotational adaptive deformation (``controller.adaptive``).
    settings : optional overrides of non-plant SPEC keys (``"simulation.dt"``,
        ``"controller.lam"``, ``"nominal.shift"``, ``"model.k1"``, …); SPEC defaults otherwise.

    Returns
    -------
    dict of length-P arrays: the SPEC §4 summaries (sigma_* in rad, error_* in m, force_max in
    N, phi_max in rad, overflow count, diverged flag, t_diverged in s or NaN).
    """
    cfg = _settings(settings)
    arrays, P = _plant_arrays(plant)
    n_cycles = int(round(t_end / cfg.dt))
    results = []
    for i in range(P):
        p = SimpleNamespace(**{k: float(arrays[k][i]) for k in PLANT_KEYS})
        results.append(_run_point_loop(p, cfg, n_cycles, adaptive))
    acc = {k: np.array([r[k] for r in results]) for k in results[0]}
    return _finish(acc, acc["count"], P)


def simulate_vectorized(
    plant: dict[str, np.ndarray],
    t_end: float,
    adaptive: bool = True,
    *,
    settings: dict | None = None,
) -> dict[str, np.ndarray]:
    """Simulate all grid points at once: NumPy arrays over points, a Python loop over cycles.

    Same arguments and results as :func:`simulate_loop`. A point that diverges keeps its
    carry frozen from the diverging cycle on, and stops contributing to its summaries.
    """
    cfg = _settings(settings)
    arrays, P = _plant_arrays(plant)
    p = SimpleNamespace(**arrays)
    nom, mp, c4, c3, c2, c1, c0 = cfg.nominal, cfg.model, *cfg.c
    tau, D, lam, ops = cfg.dt, cfg.D, cfg.lam, _ARRAY
    n_cycles = int(round(t_end / cfg.dt))

    q1, q2, v1, v2 = initial_state(p, nom, ops)
    x, v = nom.x0, nom.v0  # the nominal oscillator is the same for every point
    zeros = np.zeros(P)
    Q_prev, E, r_real_prev, r_def_prev = zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy()
    acc = {k: zeros.copy() for k in ("sd_max", "sd_sq", "sq_max", "sq_sq", "e_max", "e_sq")}
    acc.update(f_max=zeros.copy(), phi_max=zeros.copy(), overflow=np.zeros(P, np.int64))
    acc.update(diverged=np.zeros(P, bool), t_diverged=np.full(P, np.nan))
    count = np.zeros(P, np.int64)
    alive = np.ones(P, bool)

    with np.errstate(all="ignore"):  # diverging points may produce inf/NaN on the way
        for n in range(n_cycles):
            t_n = n * tau
            # 1.–2. Measure with Q_{n−1}; errors against the nominal.
            y0, y1, y2, y3, _ = output_derivatives(q1, q2, v1, v2, Q_prev, p, ops)
            n0, n1, n2, n3, n4 = vdp_derivatives(x, v, nom)
            e0 = p.l2 + nom.shift + n0 - y0
            e1, e2, e3 = n1 - y1, n2 - y2, n3 - y3
            # 3. Kinematic block.
            r_des = n4 + c4 * e3 + c3 * e2 + c2 * e1 + c1 * e0 + c0 * E
            # 4. Rotational adaptive deformation.
            if adaptive and n >= cfg.start:
                rd, o1 = _clip_array(r_des, D)
                rr, o2 = _clip_array(r_real_prev, D)
                rf, o3 = _clip_array(r_def_prev, D)
                over = o1 | o2 | o3
                phi = np.arcsin(rd / D) - np.arcsin(rr / D)
                r_def = D * np.sin(np.arcsin(rf / D) + lam * phi)
            else:
                over = np.zeros(P, bool)
                phi = zeros
                r_def = r_des
            # 5.–6. Force, plant, nominal.
            Q = force_need(q1, q2, v1, v2, r_def, mp, ops)
            s_new = rk4_plant(q1, q2, v1, v2, Q, p, tau, cfg.substeps, ops)
            x, v = rk4_vdp(x, v, nom, tau, cfg.substeps)
            # 7. Realized response.
            if cfg.average:
                y3_end = output_third(*s_new, Q, p, ops)
                r_real = (y3_end - output_third(q1, q2, v1, v2, Q, p, ops)) / tau
            else:
                r_real = output_derivatives(q1, q2, v1, v2, Q, p, ops)[4]
            # Divergence: the first cycle with a non-finite end state, Q_n or r_def,n, or a
            # too large |e0|. That cycle and all later ones are left out.
            finite = np.isfinite(Q) & np.isfinite(r_def)
            for z in s_new:
                finite &= np.isfinite(z)
            bad = alive & ~(finite & (np.abs(e0) <= cfg.error_limit))
            acc["diverged"] |= bad
            acc["t_diverged"] = np.where(bad, t_n, acc["t_diverged"])
            alive &= ~bad
            if t_n >= cfg.t_skip:
                sd = augmented_angle(r_real, r_def, D, ops)
                sq = augmented_angle(Q, force_need(q1, q2, v1, v2, r_real, mp, ops), cfg.D_q, ops)
                take = alive
                count += take
                for key, val in (("sd", sd), ("sq", sq), ("e", np.abs(e0))):
                    acc[key + "_max"] = np.where(
                        take, np.maximum(acc[key + "_max"], val), acc[key + "_max"]
                    )
                    acc[key + "_sq"] = np.where(
                        take, acc[key + "_sq"] + val * val, acc[key + "_sq"]
                    )
                acc["f_max"] = np.where(take, np.maximum(acc["f_max"], np.abs(Q)), acc["f_max"])
                acc["phi_max"] = np.where(
                    take, np.maximum(acc["phi_max"], np.abs(phi)), acc["phi_max"]
                )
                acc["overflow"] += take & over
            # Carry to cycle n+1; diverged points keep theirs frozen.
            E = np.where(alive, E + tau * e0, E)
            q1, q2, v1, v2 = (
                np.where(alive, new, old) for new, old in zip(s_new, (q1, q2, v1, v2), strict=True)
            )
            Q_prev = np.where(alive, Q, Q_prev)
            r_real_prev = np.where(alive, r_real, r_real_prev)
            r_def_prev = np.where(alive, r_def, r_def_prev)
            if not alive.any():
                break
    return _finish(acc, count, P)


# --------------------------------------------------------------------------------------
# SPEC §6 check values and the benchmark command line
# --------------------------------------------------------------------------------------

#: (plant overrides, adaptive, {summary: SPEC §6 value}); t_end 3 s for all, P = 3 copies.
CHECK_CASES = (
    (
        "m2 1.5, adaptive",
        {"m2": 1.5},
        True,
        {
            "sigma_d_max": 2.607012e-3,
            "sigma_q_max": 2.607036e-4,
            "error_max": 1.093217e-5,
            "force_max": 5.182553,
            "phi_max": 1.167289e-3,
        },
    ),
    (
        "m2 1.5, non-adaptive",
        {"m2": 1.5},
        False,
        {
            "sigma_d_max": 2.572867e-3,
            "sigma_q_max": 2.572891e-4,
            "error_max": 4.124850e-5,
            "force_max": 5.179905,
            "phi_max": 0.0,
        },
    ),
    (
        "b1 0.3, b2 0.2, adaptive",
        {"b1": 0.3, "b2": 0.2},
        True,
        {
            "sigma_d_max": 1.918186e-4,
            "sigma_q_max": 1.918210e-5,
            "error_max": 1.433695e-5,
            "force_max": 6.102602,
            "phi_max": 1.959373e-2,
        },
    ),
)
CHECK_T_END = 3.0
#: SPEC prints 7 significant digits: allow their rounding plus a little.
CHECK_RTOL = 1.0e-6


def _rel(a, b):
    """Relative deviation |a − b| / |b| (absolute where b = 0)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.abs(a - b) / np.where(b == 0.0, 1.0, np.abs(b))


def _derivative_self_test() -> float:
    """Check the hand-derived chains against central differences; return the worst rel. error.

    y_{j+1} is compared with d/dt y_j along the plant flow (held Q), F1^(j+1) with dF1^(j)/dΔ,
    and the van der Pol x^(j+1) with d/dt x^(j), on states away from and inside the kink.
    """
    worst = 0.0
    h = 1e-6
    for pvals, state, Q in (
        ({"b1": 0.3, "b2": 0.2}, (0.2512, 0.1501, 0.03, -0.02), 5.0),
        (
            {"b1": 0.7, "b2": 0.1, "kc": 1e4, "k6": 0.0, "eps": 1e-3, "m2": 1.3},
            (0.2003, 0.1001, 0.01, 0.02),
            2.0,
        ),
    ):
        p = SimpleNamespace(**{**PAPER_PLANT, **pvals})

        def flow(s, dt, p=p, Q=Q):
            return rk4_plant(*s, Q, p, dt, 1)

        y = output_derivatives(*state, Q, p)
        yp = output_derivatives(*flow(state, h), Q, p)
        ym = output_derivatives(*flow(state, -h), Q, p)
        for j in range(4):
            fd = (yp[j] - ym[j]) / (2 * h)
            worst = max(worst, abs(fd - y[j + 1]) / max(abs(y[j + 1]), 1e-3))
        delta = state[0] - state[1] - p.l1
        dh = 1e-7
        Fp, Fm, F0 = spring1(delta + dh, p), spring1(delta - dh, p), spring1(delta, p)
        for j in range(2):
            fd = (Fp[j] - Fm[j]) / (2 * dh)
            worst = max(worst, abs(fd - F0[j + 1]) / max(abs(F0[j + 1]), 1.0))
        fd3 = (Fp[2] - Fm[2]) / (2 * dh)
        F3 = spring1_third(delta, p)
        worst = max(worst, abs(fd3 - F3) / max(abs(F3), 1.0))
        # Q̂ inverts the model's q2'''' (model = frictionless copy of p).
        mp = SimpleNamespace(**{k: getattr(p, k) for k in MODEL_KEYS})
        Qh = force_need(*state, 123.0, mp)
        y4 = output_derivatives(*state, Qh, SimpleNamespace(**vars(mp), b1=0.0, b2=0.0))[4]
        worst = max(worst, abs(y4 - 123.0) / 123.0)
    nom = SimpleNamespace(
        **{k.split(".", 1)[1]: v for k, v in DEFAULT_SETTINGS.items() if k.startswith("nominal.")}
    )
    xs = (0.013, -0.4)
    d0 = vdp_derivatives(*xs, nom)
    dp = vdp_derivatives(*rk4_vdp(*xs, nom, h, 1), nom)
    dm = vdp_derivatives(*rk4_vdp(*xs, nom, -h, 1), nom)
    for j in range(4):
        fd = (dp[j] - dm[j]) / (2 * h)
        worst = max(worst, abs(fd - d0[j + 1]) / max(abs(d0[j + 1]), 1e-3))
    return worst


def run_check(functions: dict, verbose: bool = True) -> bool:
    """Run the SPEC §6 cases through every function in ``functions`` (name → simulate).

    Passes when each reproduces SPEC to CHECK_RTOL (no divergence, no overflow) and all of
    them agree with the first to 1e-12 relative on every summary.
    """
    ok = True
    report = {"spec_max_rel": {}, "cross_max_rel": {}}
    for label, overrides, adaptive, expected in CHECK_CASES:
        plant = {k: np.full(3, v) for k, v in overrides.items()}
        outs = {name: fn(plant, CHECK_T_END, adaptive) for name, fn in functions.items()}
        ref_name = next(iter(outs))
        for name, out in outs.items():
            dev = max(float(np.max(_rel(out[k], v))) for k, v in expected.items())
            report["spec_max_rel"].setdefault(name, []).append(dev)
            flags = bool(out["diverged"].any()) or bool(out["overflow"].any())
            if dev > CHECK_RTOL or flags:
                ok = False
            cross = 0.0
            for k in SUMMARY_KEYS:
                if k in ("overflow", "diverged"):
                    ok &= bool(np.array_equal(out[k], outs[ref_name][k]))
                elif k == "t_diverged":
                    ok &= bool(np.array_equal(np.isnan(out[k]), np.isnan(outs[ref_name][k])))
                else:
                    cross = max(cross, float(np.max(_rel(out[k], outs[ref_name][k]))))
            report["cross_max_rel"].setdefault(name, []).append(cross)
            if cross > 1e-12:
                ok = False
            if verbose:
                vals = ", ".join(f"{k}={out[k][0]:.7g}" for k in expected)
                print(
                    f"[{label}] {name}: {vals}; max rel dev vs SPEC {dev:.2e}, "
                    f"vs {ref_name} {cross:.2e}",
                    file=sys.stderr,
                )
    fd = _derivative_self_test()
    report["derivative_fd_max_rel"] = fd
    if fd > 1e-6:
        ok = False
    if verbose:
        print(f"closed-form derivatives vs central differences: max rel {fd:.2e}", file=sys.stderr)
        print(json.dumps({"check": "pass" if ok else "FAIL", **report}), file=sys.stderr)
    return ok


def m2_grid(points: int) -> dict[str, np.ndarray]:
    """The benchmark grid: plant.m2 from 0.5 to 2.0 kg, everything else at the preset."""
    return {"m2": np.linspace(0.5, 2.0, points)}


def _time(fn, plant, t_end, repeats):
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(plant, t_end, True)
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=8, help="grid points (m2 0.5..2.0)")
    parser.add_argument("--t-end", type=float, default=1.0, help="simulated seconds")
    parser.add_argument(
        "--forms", default="loop,vectorized", help="comma-separated forms to time: loop, vectorized"
    )
    parser.add_argument("--repeats", type=int, default=1, help="time the best of this many")
    parser.add_argument(
        "--check",
        action="store_true",
        help="run the SPEC §6 check (both forms) and exit 1 on mismatch",
    )
    args = parser.parse_args(argv)
    forms = {"loop": simulate_loop, "vectorized": simulate_vectorized}
    if args.check:
        return 0 if run_check(forms) else 1
    plant = m2_grid(args.points)
    n_cycles = int(round(args.t_end / DEFAULT_SETTINGS["simulation.dt"]))
    result = {
        "implementation": "numpy_reference",
        "points": args.points,
        "t_end": args.t_end,
        "cycles": n_cycles,
        "repeats": args.repeats,
        "forms": {},
    }
    for name in args.forms.split(","):
        seconds = _time(forms[name], plant, args.t_end, args.repeats)
        result["forms"][name] = {
            "seconds": seconds,
            "cycles_per_second": args.points * n_cycles / seconds,
        }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
