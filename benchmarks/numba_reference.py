"""Compiled-scalar Numba reference implementation of the fpijax closed loop (SPEC §1–§4).

An independent implementation written from ``shared/SPEC.md`` alone, to check and to time the
JAX package against. It imports nothing from ``fpijax`` (nor from the NumPy reference beside
it, except in ``--check``, where both are compared) and no JAX.

The whole closed loop of one grid point is one ``@numba.njit`` function of scalar float64
math; two drivers run it over the grid:

- :func:`simulate_serial` – one point after another on one core;
- :func:`simulate_parallel` – ``numba.prange`` over points, on all of Numba's threads.

Units are SI throughout: m, kg, s, N; angles in rad.

Run as a script::

    python benchmarks/numba_reference.py --points 64 --t-end 1.0    # prints one JSON object
    python benchmarks/numba_reference.py --check                   # SPEC §6 check values

Choices where SPEC is silent (the same as in ``numpy_reference.py``):

- ``overflow`` counts the cycles in which one of the rotation's inputs (r_des,n, r_real,n−1,
  r_def,n−1) had to be clipped to (1 − 1e-12)·D; the metric angles clip silently.
- Every summary, ``overflow`` included, covers the cycles with t_n ≥ t_skip before a divergence.
- A non-finite e0 counts as diverging; with no cycle to summarise the max/rms values are NaN.
- Newton for the initial elongation stops when the step is ≤ 1e-15·|Δ1| (at most 100 steps).

The kernels use ``error_model="numpy"`` so that a diverging point produces inf/NaN (and is
flagged) instead of raising ZeroDivisionError, and no ``fastmath``, so that the arithmetic is
evaluated exactly in the order written (no reassociation, no FMA contraction).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numba
import numpy as np

# --------------------------------------------------------------------------------------
# Parameters and defaults
# --------------------------------------------------------------------------------------

#: Plant keys of SPEC §1 with the ``paper`` preset (kg, N/m, N/m⁶, m, N·s/m), in the column
#: order of the parameter arrays handed to the kernels.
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
MODEL_KEYS: tuple[str, ...] = tuple(k for k in PLANT_KEYS if k not in ("b1", "b2"))
# Column indices (module-level ints are compile-time constants for Numba).
M1, M2, K1, K2, KC, K6, EPS, L1, L2, B1, B2 = range(11)

#: Every non-plant setting, spelled as the SPEC's YAML keys, with the SPEC defaults.
DEFAULT_SETTINGS: dict[str, object] = {
    "simulation.dt": 1.0e-3,  # control cycle τ (s)
    "simulation.substeps": 4,  # RK4 substeps per cycle, plant and nominal alike
    "simulation.error_limit": 1.0,  # |e0| (m) beyond which a run diverges
    "simulation.t_skip": 0.0,  # summaries cover t_n >= t_skip (s)
    "controller.Lambda": 20.0,  # common Λ (1/s), or a list of five
    "controller.lam": 0.5,  # λ
    "controller.D": 1.0e4,  # augmentation norm for q2'''' signals (m/s⁴)
    "controller.D_q": 1.0e3,  # augmentation norm for forces (N)
    "controller.start": 1,  # first adaptive cycle
    "controller.response": "average",  # "average" (cycle average) or "start"
    "nominal.m": 5.0,  # van der Pol mass (kg)
    "nominal.k": 500.0,  # (N/m)
    "nominal.a": 0.01,  # (m)
    "nominal.mu": 1.0e5,  # (N·s/m³)
    "nominal.x0": 1.0e-4,  # (m)
    "nominal.v0": 0.0,  # (m/s)
    "nominal.shift": 0.05,  # q2N = l2 + shift + x (m)
}
NOMINAL_KEYS: tuple[str, ...] = ("m", "k", "a", "mu", "x0", "v0", "shift")
NM, NK, NA, NMU, NX0, NV0, NSHIFT = range(7)

#: Float summary columns of the kernels' output, then the two integer/bool ones.
FLOAT_SUMMARIES: tuple[str, ...] = (
    "sigma_d_max",
    "sigma_d_rms",
    "sigma_q_max",
    "sigma_q_rms",
    "error_max",
    "error_rms",
    "force_max",
    "phi_max",
    "t_diverged",
)
CLIP = 1.0 - 1.0e-12
NEWTON_RTOL = 1.0e-15
NEWTON_MAXITER = 100

_jit = numba.njit(cache=False, error_model="numpy")


# --------------------------------------------------------------------------------------
# Hand-derived closed forms, scalar float64
# --------------------------------------------------------------------------------------


@_jit
def _smooth_min(delta, eps):
    """σ(Δ) = ½(Δ − √(Δ²+ε²)) (m), σ'(Δ), σ''(Δ) (1/m).

    σ' = ½(1 − Δ/R), σ'' = −½ ε²/R³ with R = √(Δ²+ε²). For Δ ≥ 0 the plain forms cancel
    (σ ≈ −ε²/4Δ ≈ −5e-8 m at the biased point), so the conjugate forms are used there.
    """
    R = math.sqrt(delta * delta + eps * eps)
    if delta >= 0.0:
        s0 = -0.5 * eps * eps / (delta + R)
        s1 = 0.5 * eps * eps / (R * (R + delta))
    else:
        s0 = 0.5 * (delta - R)
        s1 = 0.5 * (1.0 - delta / R)
    s2 = -0.5 * eps * eps / (R * R * R)
    return s0, s1, s2


@_jit
def _spring1(delta, k1, kc, k6, eps):
    """F1 (N), F1' (N/m), F1'' (N/m²) of F1(Δ) = k1 Δ + (kc − k1) σ − k6 σ⁶.

    F1'  = k1 + (kc − k1) σ' − 6 k6 σ⁵ σ'
    F1'' = (kc − k1) σ'' − k6 (30 σ⁴ σ'² + 6 σ⁵ σ'')
    """
    s0, s1, s2 = _smooth_min(delta, eps)
    s02 = s0 * s0
    s04 = s02 * s02
    s05 = s04 * s0
    dk = kc - k1
    F = k1 * delta + dk * s0 - k6 * (s04 * s02)
    F1 = k1 + dk * s1 - 6.0 * k6 * s05 * s1
    F2 = dk * s2 - k6 * (30.0 * s04 * s1 * s1 + 6.0 * s05 * s2)
    return F, F1, F2


@_jit
def _spring1_third(delta, k1, kc, k6, eps):
    """F1''' (N/m³) = (kc − k1) σ''' − k6 (120 σ³σ'³ + 90 σ⁴σ'σ'' + 6 σ⁵σ'''), σ''' = 3/2 ε²Δ/R⁵.

    Not needed by the loop (q2'''' under a held force involves F1'' at most); ``--check``
    compares it with a difference quotient of F1''.
    """
    s0, s1, s2 = _smooth_min(delta, eps)
    R = math.sqrt(delta * delta + eps * eps)
    s3 = 1.5 * eps * eps * delta / (R * R * R * R * R)
    return (kc - k1) * s3 - k6 * (
        120.0 * s0 * s0 * s0 * s1 * s1 * s1
        + 90.0 * s0 * s0 * s0 * s0 * s1 * s2
        + 6.0 * s0 * s0 * s0 * s0 * s0 * s3
    )


@_jit
def _spring1_force(delta, k1, kc, k6, eps):
    """F1(Δ) (N) alone, for the RK4 right-hand side."""
    s0 = _smooth_min(delta, eps)[0]
    s02 = s0 * s0
    return k1 * delta + (kc - k1) * s0 - k6 * (s02 * s02 * s02)


@_jit
def _accelerations(q1, q2, v1, v2, Q, p):
    """(q1'', q2'') (m/s²) of the exact plant, friction included; p holds the plant columns."""
    f = _spring1_force(q1 - q2 - p[L1], p[K1], p[KC], p[K6], p[EPS]) + p[B1] * (v1 - v2)
    a1 = (Q - f) / p[M1]
    a2 = (f - p[K2] * (q2 - p[L2]) - p[B2] * v2) / p[M2]
    return a1, a2


@_jit
def _outputs(q1, q2, v1, v2, Q, p):
    """y0..y4 = q2 … q2'''' (m … m/s⁴) at state s under a held force Q: exact Lie derivatives.

    d = Δ1' = v1 − v2, link force f = F1 + b1 d (N):
        q1'' = (Q − f)/m1, q2'' = (f − k2 Δ2 − b2 v2)/m2, d' = q1'' − q2''
        f' = F1' d + b1 d'  (Q enters y3 through d' when b1 > 0)
        q1''' = −f'/m1, q2''' = (f' − k2 v2 − b2 q2'')/m2, d'' = q1''' − q2'''
        f'' = F1'' d² + F1' d' + b1 d'',  q2'''' = (f'' − k2 q2'' − b2 q2''')/m2
    """
    d = v1 - v2
    F, F1, F2 = _spring1(q1 - q2 - p[L1], p[K1], p[KC], p[K6], p[EPS])
    f = F + p[B1] * d
    a1 = (Q - f) / p[M1]
    a2 = (f - p[K2] * (q2 - p[L2]) - p[B2] * v2) / p[M2]
    dd = a1 - a2
    fd = F1 * d + p[B1] * dd
    j1 = -fd / p[M1]
    j2 = (fd - p[K2] * v2 - p[B2] * a2) / p[M2]
    ddd = j1 - j2
    fdd = F2 * d * d + F1 * dd + p[B1] * ddd
    s2 = (fdd - p[K2] * a2 - p[B2] * j2) / p[M2]
    return q2, v2, a2, j2, s2


@_jit
def _third(q1, q2, v1, v2, Q, p):
    """y3 = q2''' (m/s³) alone, for the realized response."""
    d = v1 - v2
    F, F1, _ = _spring1(q1 - q2 - p[L1], p[K1], p[KC], p[K6], p[EPS])
    f = F + p[B1] * d
    a1 = (Q - f) / p[M1]
    a2 = (f - p[K2] * (q2 - p[L2]) - p[B2] * v2) / p[M2]
    fd = F1 * d + p[B1] * (a1 - a2)
    return (fd - p[K2] * v2 - p[B2] * a2) / p[M2]


@_jit
def _force_need(q1, q2, v1, v2, r, mp):
    """Q̂(s, r) (N) of the frictionless model (columns M1..L2 of mp), r in m/s⁴.

    Q̂ = F1 + m1·( q2'' + (m2·r − F1''·d² + k2·q2'') / F1' ),  q2'' = (F1 − F2)/m2
    """
    d = v1 - v2
    F, F1, F2 = _spring1(q1 - q2 - mp[L1], mp[K1], mp[KC], mp[K6], mp[EPS])
    q2dd = (F - mp[K2] * (q2 - mp[L2])) / mp[M2]
    return F + mp[M1] * (q2dd + (mp[M2] * r - F2 * d * d + mp[K2] * q2dd) / F1)


@_jit
def _vdp_acc(x, v, nom):
    """x'' (m/s²) of m x'' + μ (x² − a²) x' + k x = 0."""
    return -(nom[NMU] * (x * x - nom[NA] * nom[NA]) * v + nom[NK] * x) / nom[NM]


@_jit
def _vdp_derivs(x, v, nom):
    """x … x'''' of the van der Pol oscillator as Lie derivatives of its field:

    m x''' = −2μ x x'² − μ (x² − a²) x'' − k x'
    m x'''' = −2μ x'³ − 6μ x x' x'' − μ (x² − a²) x''' − k x''
    """
    m, k, mu = nom[NM], nom[NK], nom[NMU]
    g = x * x - nom[NA] * nom[NA]
    x2 = -(mu * g * v + k * x) / m
    x3 = -(2.0 * mu * x * v * v + mu * g * x2 + k * v) / m
    x4 = -(2.0 * mu * v * v * v + 6.0 * mu * x * v * x2 + mu * g * x3 + k * x2) / m
    return x, v, x2, x3, x4


@_jit
def _rk4_plant(q1, q2, v1, v2, Q, p, tau, substeps):
    """One cycle τ (s) of the plant under the held force Q (N): classic RK4 in substeps."""
    h = tau / substeps
    for _ in range(substeps):
        a1, a2 = _accelerations(q1, q2, v1, v2, Q, p)
        kq1, kq2, kv1, kv2 = v1, v2, a1, a2
        sq1, sq2 = q1 + 0.5 * h * kq1, q2 + 0.5 * h * kq2
        sv1, sv2 = v1 + 0.5 * h * kv1, v2 + 0.5 * h * kv2
        a1, a2 = _accelerations(sq1, sq2, sv1, sv2, Q, p)
        lq1, lq2, lv1, lv2 = sv1, sv2, a1, a2
        sq1, sq2 = q1 + 0.5 * h * lq1, q2 + 0.5 * h * lq2
        sv1, sv2 = v1 + 0.5 * h * lv1, v2 + 0.5 * h * lv2
        a1, a2 = _accelerations(sq1, sq2, sv1, sv2, Q, p)
        mq1, mq2, mv1, mv2 = sv1, sv2, a1, a2
        sq1, sq2 = q1 + h * mq1, q2 + h * mq2
        sv1, sv2 = v1 + h * mv1, v2 + h * mv2
        a1, a2 = _accelerations(sq1, sq2, sv1, sv2, Q, p)
        nq1, nq2, nv1, nv2 = sv1, sv2, a1, a2
        q1 = q1 + h / 6.0 * (kq1 + 2.0 * lq1 + 2.0 * mq1 + nq1)
        q2 = q2 + h / 6.0 * (kq2 + 2.0 * lq2 + 2.0 * mq2 + nq2)
        v1 = v1 + h / 6.0 * (kv1 + 2.0 * lv1 + 2.0 * mv1 + nv1)
        v2 = v2 + h / 6.0 * (kv2 + 2.0 * lv2 + 2.0 * mv2 + nv2)
    return q1, q2, v1, v2


@_jit
def _rk4_vdp(x, v, nom, tau, substeps):
    """One cycle τ (s) of the van der Pol oscillator: RK4, same substeps as the plant."""
    h = tau / substeps
    for _ in range(substeps):
        a1 = _vdp_acc(x, v, nom)
        xa, va = x + 0.5 * h * v, v + 0.5 * h * a1
        a2 = _vdp_acc(xa, va, nom)
        xb, vb = x + 0.5 * h * va, v + 0.5 * h * a2
        a3 = _vdp_acc(xb, vb, nom)
        xc, vc = x + h * vb, v + h * a3
        a4 = _vdp_acc(xc, vc, nom)
        x = x + h / 6.0 * (v + 2.0 * va + 2.0 * vb + vc)
        v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return x, v


@_jit
def _clip(x, D):
    """Clip |x| to (1 − 1e-12)·D where |x| ≥ D; return (x, clipped)."""
    if abs(x) >= D:
        return math.copysign(CLIP * D, x), True
    return x, False


@_jit
def _angle(a, b, D):
    """∠_D(a, b) = 2·atan2(|â − b̂|, |â + b̂|) (rad) on â = [a, √(D² − a²)]/D (never arccos).

    √(D²−a²) − √(D²−b²) is written as (b − a)(b + a)/(√(D²−a²) + √(D²−b²)): no cancellation.
    """
    a = _clip(a, D)[0]
    b = _clip(b, D)[0]
    ca = math.sqrt((D - a) * (D + a))
    cb = math.sqrt((D - b) * (D + b))
    diff = math.hypot(a - b, (b - a) * (b + a) / (ca + cb))
    summ = math.hypot(a + b, ca + cb)
    return 2.0 * math.atan2(diff, summ)


# --------------------------------------------------------------------------------------
# One grid point's closed loop, and the two drivers
# --------------------------------------------------------------------------------------


@_jit
def _run_point(p, mp, nom, c, ctrl, n_cycles, adaptive, average, fout, iout, i):
    """Simulate grid point i (plant columns p) and write its summaries to fout[i], iout[i].

    ctrl = (dt s, substeps, lam, D m/s⁴, D_q N, start, error_limit m, t_skip s);
    c = (c4, c3, c2, c1, c0) of Π (s + Λ_i). SPEC §3 steps 1–7 in order for n = 0..N−1.
    """
    tau = ctrl[0]
    substeps = int(ctrl[1])
    lam, D, Dq = ctrl[2], ctrl[3], ctrl[4]
    start = int(ctrl[5])
    error_limit, t_skip = ctrl[6], ctrl[7]
    c4, c3, c2, c1, c0 = c[0], c[1], c[2], c[3], c[4]

    # Initial state on the nominal: Newton for F1(Δ1*) = F2(q2 − l2) from F2/k1.
    x, v = nom[NX0], nom[NV0]
    q2 = p[L2] + nom[NSHIFT] + x
    target = p[K2] * (q2 - p[L2])
    delta = target / p[K1]
    for _ in range(NEWTON_MAXITER):
        F, F1, _F2 = _spring1(delta, p[K1], p[KC], p[K6], p[EPS])
        step = (F - target) / F1
        delta = delta - step
        if abs(step) <= NEWTON_RTOL * abs(delta):
            break
    q1 = q2 + p[L1] + delta
    v1 = v
    v2 = v

    Q_prev = 0.0  # Q_{−1} = 0
    E = 0.0  # E_0 = 0
    r_real_prev = 0.0  # r_real,−1 = 0
    r_def_prev = 0.0  # r_def,−1 = 0
    sd_max = sd_sq = sq_max = sq_sq = e_max = e_sq = f_max = phi_max = 0.0
    count = 0
    overflow = 0
    diverged = False
    t_div = math.nan
    for n in range(n_cycles):
        t_n = n * tau
        # 1. Measure y0..y3 at s_n with Q_{n−1}.  2. Errors (nominal Lie derivatives).
        y0, y1, y2, y3, _y4 = _outputs(q1, q2, v1, v2, Q_prev, p)
        n0, n1, n2, n3, n4 = _vdp_derivs(x, v, nom)
        e0 = p[L2] + nom[NSHIFT] + n0 - y0
        e1 = n1 - y1
        e2 = n2 - y2
        e3 = n3 - y3
        # 3. Kinematic block.
        r_des = n4 + c4 * e3 + c3 * e2 + c2 * e1 + c1 * e0 + c0 * E
        # 4. Rotational adaptive deformation, reduced to the scalar angle update.
        over = False
        if adaptive and n >= start:
            rd, o1 = _clip(r_des, D)
            rr, o2 = _clip(r_real_prev, D)
            rf, o3 = _clip(r_def_prev, D)
            over = o1 or o2 or o3
            phi = math.asin(rd / D) - math.asin(rr / D)
            r_def = D * math.sin(math.asin(rf / D) + lam * phi)
        else:
            phi = 0.0
            r_def = r_des
        # 5. Force need of the approximate model.  6. Plant (held Q) and nominal.
        Q = _force_need(q1, q2, v1, v2, r_def, mp)
        nq1, nq2, nv1, nv2 = _rk4_plant(q1, q2, v1, v2, Q, p, tau, substeps)
        nx, nv = _rk4_vdp(x, v, nom, tau, substeps)
        # 7. Realized response.
        if average:
            r_real = (_third(nq1, nq2, nv1, nv2, Q, p) - _third(q1, q2, v1, v2, Q, p)) / tau
        else:
            r_real = _outputs(q1, q2, v1, v2, Q, p)[4]
        finite = (
            math.isfinite(nq1)
            and math.isfinite(nq2)
            and math.isfinite(nv1)
            and math.isfinite(nv2)
            and math.isfinite(Q)
            and math.isfinite(r_def)
        )
        if not (finite and abs(e0) <= error_limit):
            diverged = True  # summaries cover the cycles before n; the carry stops here
            t_div = t_n
            break
        if t_n >= t_skip:
            sd = _angle(r_real, r_def, D)
            sq = _angle(Q, _force_need(q1, q2, v1, v2, r_real, mp), Dq)
            count += 1
            sd_max = max(sd_max, sd)
            sd_sq += sd * sd
            sq_max = max(sq_max, sq)
            sq_sq += sq * sq
            e_max = max(e_max, abs(e0))
            e_sq += e0 * e0
            f_max = max(f_max, abs(Q))
            phi_max = max(phi_max, abs(phi))
            if over:
                overflow += 1
        E = E + tau * e0
        q1, q2, v1, v2 = nq1, nq2, nv1, nv2
        x, v = nx, nv
        Q_prev = Q
        r_real_prev = r_real
        r_def_prev = r_def

    if count > 0:
        fout[i, 0] = sd_max
        fout[i, 1] = math.sqrt(sd_sq / count)
        fout[i, 2] = sq_max
        fout[i, 3] = math.sqrt(sq_sq / count)
        fout[i, 4] = e_max
        fout[i, 5] = math.sqrt(e_sq / count)
        fout[i, 6] = f_max
        fout[i, 7] = phi_max
    else:
        for j in range(8):
            fout[i, j] = math.nan
    fout[i, 8] = t_div
    iout[i, 0] = overflow
    iout[i, 1] = 1 if diverged else 0


@_jit
def _serial_kernel(params, mp, nom, c, ctrl, n_cycles, adaptive, average, fout, iout):
    for i in range(params.shape[0]):
        _run_point(params[i], mp, nom, c, ctrl, n_cycles, adaptive, average, fout, iout, i)


@numba.njit(parallel=True, cache=False, error_model="numpy")
def _parallel_kernel(params, mp, nom, c, ctrl, n_cycles, adaptive, average, fout, iout):
    for i in numba.prange(params.shape[0]):
        _run_point(params[i], mp, nom, c, ctrl, n_cycles, adaptive, average, fout, iout, i)


def kinematic_coefficients(lambdas) -> np.ndarray:
    """[c4, c3, c2, c1, c0] of s⁵ + c4 s⁴ + … + c0 = Π_{i=1..5} (s + Λ_i) (Λ in 1/s)."""
    poly = np.array([1.0])
    for lam in lambdas:
        poly = np.convolve(poly, [1.0, float(lam)])
    return poly[1:].copy()


def _prepare(plant: dict, settings: dict | None):
    """Parameter arrays for the kernels: (P, 11) plant, model, nominal, c, ctrl, response."""
    unknown = set(plant) - set(PLANT_KEYS)
    if unknown:
        raise ValueError(f"unknown plant keys {sorted(unknown)}")
    arrays = {k: np.atleast_1d(np.asarray(v, dtype=np.float64)) for k, v in plant.items()}
    shapes = {a.shape for a in arrays.values()}
    if len(shapes) > 1 or any(len(s) != 1 for s in shapes):
        raise ValueError("plant arrays must be 1-D and of equal length")
    P = next(iter(shapes))[0] if shapes else 1
    params = np.empty((P, len(PLANT_KEYS)))
    for j, key in enumerate(PLANT_KEYS):
        params[:, j] = arrays.get(key, PAPER_PLANT[key])

    merged = dict(DEFAULT_SETTINGS)
    model = {k: PAPER_PLANT[k] for k in MODEL_KEYS}
    for key, value in (settings or {}).items():
        if key.startswith("model."):
            name = key.split(".", 1)[1]
            if name not in MODEL_KEYS:
                raise ValueError(f"{key}: the model form is frictionless, no such key")
            model[name] = float(value)
        elif key in merged:
            merged[key] = value
        else:
            raise ValueError(f"unknown setting {key!r}")
    # The model uses the same column layout; its (absent) friction columns are zero.
    mp = np.array([model.get(k, 0.0) for k in PLANT_KEYS])
    nom = np.array([float(merged["nominal." + k]) for k in NOMINAL_KEYS])
    lam = merged["controller.Lambda"]
    lambdas = [lam] * 5 if np.isscalar(lam) else list(lam)
    if len(lambdas) != 5:
        raise ValueError("controller.Lambda must be one value or a list of five")
    ctrl = np.array(
        [
            merged["simulation.dt"],
            merged["simulation.substeps"],
            merged["controller.lam"],
            merged["controller.D"],
            merged["controller.D_q"],
            merged["controller.start"],
            merged["simulation.error_limit"],
            merged["simulation.t_skip"],
        ],
        dtype=np.float64,
    )
    if merged["controller.response"] not in ("average", "start"):
        raise ValueError("controller.response must be 'average' or 'start'")
    average = merged["controller.response"] == "average"
    return params, mp, nom, kinematic_coefficients(lambdas), ctrl, average


def _simulate(kernel, plant, t_end, adaptive, settings):
    params, mp, nom, c, ctrl, average = _prepare(plant, settings)
    P = params.shape[0]
    n_cycles = int(round(t_end / ctrl[0]))
    fout = np.empty((P, len(FLOAT_SUMMARIES)))
    iout = np.zeros((P, 2), dtype=np.int64)
    kernel(params, mp, nom, c, ctrl, n_cycles, bool(adaptive), average, fout, iout)
    out = {k: fout[:, j].copy() for j, k in enumerate(FLOAT_SUMMARIES)}
    out["overflow"] = iout[:, 0].copy()
    out["diverged"] = iout[:, 1].astype(bool)
    return out


def simulate_serial(
    plant: dict[str, np.ndarray],
    t_end: float,
    adaptive: bool = True,
    *,
    settings: dict | None = None,
) -> dict[str, np.ndarray]:
    """Simulate the grid one point after another in compiled scalar code (one core).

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
    return _simulate(_serial_kernel, plant, t_end, adaptive, settings)


def simulate_parallel(
    plant: dict[str, np.ndarray],
    t_end: float,
    adaptive: bool = True,
    *,
    settings: dict | None = None,
) -> dict[str, np.ndarray]:
    """Like :func:`simulate_serial`, with ``numba.prange`` spreading the points over threads.

    The per-point code is the same function, so the results are bit-identical to the serial
    form; only the order in which points are visited differs.
    """
    return _simulate(_parallel_kernel, plant, t_end, adaptive, settings)


def derivative_self_test() -> float:
    """Compare the compiled closed forms with central differences; return the worst rel. error.

    y_{j+1} against d/dt y_j along the plant flow (held Q, one RK4 step of ±h), F1'' and F1'''
    against dF1'/dΔ and dF1''/dΔ, Q̂ against the model's q2'''' it must produce, and the van der
    Pol x^(j+1) against d/dt x^(j).
    """
    worst = 0.0
    h = 1e-6
    cases = (
        ({"b1": 0.3, "b2": 0.2}, (0.2512, 0.1501, 0.03, -0.02), 5.0),
        (
            {"b1": 0.7, "b2": 0.1, "kc": 1e4, "k6": 0.0, "eps": 1e-3, "m2": 1.3},
            (0.2003, 0.1001, 0.01, 0.02),
            2.0,
        ),
    )
    for pvals, (q1, q2, v1, v2), Q in cases:
        p = np.array([pvals.get(k, PAPER_PLANT[k]) for k in PLANT_KEYS])
        y = _outputs(q1, q2, v1, v2, Q, p)
        yp = _outputs(*_rk4_plant(q1, q2, v1, v2, Q, p, h, 1), Q, p)
        ym = _outputs(*_rk4_plant(q1, q2, v1, v2, Q, p, -h, 1), Q, p)
        for j in range(4):
            fd = (yp[j] - ym[j]) / (2 * h)
            worst = max(worst, abs(fd - y[j + 1]) / max(abs(y[j + 1]), 1e-3))
        delta, dh = q1 - q2 - p[L1], 1e-7
        sp = (p[K1], p[KC], p[K6], p[EPS])
        Fp, Fm, F0 = _spring1(delta + dh, *sp), _spring1(delta - dh, *sp), _spring1(delta, *sp)
        for j in range(2):
            fd = (Fp[j] - Fm[j]) / (2 * dh)
            worst = max(worst, abs(fd - F0[j + 1]) / max(abs(F0[j + 1]), 1.0))
        F3 = _spring1_third(delta, *sp)
        worst = max(worst, abs((Fp[2] - Fm[2]) / (2 * dh) - F3) / max(abs(F3), 1.0))
        mp = p.copy()
        mp[B1] = mp[B2] = 0.0
        Qh = _force_need(q1, q2, v1, v2, 123.0, mp)
        worst = max(worst, abs(_outputs(q1, q2, v1, v2, Qh, mp)[4] - 123.0) / 123.0)
    nom = np.array([float(DEFAULT_SETTINGS["nominal." + k]) for k in NOMINAL_KEYS])
    x, v = 0.013, -0.4
    d0 = _vdp_derivs(x, v, nom)
    dp = _vdp_derivs(*_rk4_vdp(x, v, nom, h, 1), nom)
    dm = _vdp_derivs(*_rk4_vdp(x, v, nom, -h, 1), nom)
    for j in range(4):
        worst = max(worst, abs((dp[j] - dm[j]) / (2 * h) - d0[j + 1]) / max(abs(d0[j + 1]), 1e-3))
    return worst


# --------------------------------------------------------------------------------------
# SPEC §6 check and the benchmark command line
# --------------------------------------------------------------------------------------

#: (label, plant overrides, adaptive, SPEC §6 values); t_end 3 s, P = 3 copies of the point.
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
CHECK_RTOL = 1.0e-6  # SPEC prints 7 significant digits
CROSS_RTOL = 1.0e-12


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.abs(a - b) / np.where(b == 0.0, 1.0, np.abs(b))


def run_check(verbose: bool = True) -> bool:
    """SPEC §6 through both Numba forms, and against the NumPy reference when it is beside us.

    Passes when each form reproduces SPEC to CHECK_RTOL with no divergence or overflow, every
    form agrees with the serial one to CROSS_RTOL on every summary, and the closed forms pass
    :func:`derivative_self_test`.
    """
    functions = {"numba_serial": simulate_serial, "numba_parallel": simulate_parallel}
    try:  # optional cross-check against the other reference implementation
        sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
        import numpy_reference as npref

        functions["numpy_loop"] = npref.simulate_loop
        functions["numpy_vectorized"] = npref.simulate_vectorized
    except ImportError:
        pass
    ok = True
    report: dict = {"spec_max_rel": {}, "cross_max_rel_vs_numba_serial": {}}
    for label, overrides, adaptive, expected in CHECK_CASES:
        plant = {k: np.full(3, v) for k, v in overrides.items()}
        outs = {name: fn(plant, CHECK_T_END, adaptive) for name, fn in functions.items()}
        ref = outs["numba_serial"]
        for name, out in outs.items():
            dev = max(float(np.max(_rel(out[k], v))) for k, v in expected.items())
            cross = max(
                float(np.max(_rel(out[k], ref[k]))) for k in FLOAT_SUMMARIES if k != "t_diverged"
            )
            same_flags = (
                np.array_equal(out["overflow"], ref["overflow"])
                and np.array_equal(out["diverged"], ref["diverged"])
                and np.array_equal(np.isnan(out["t_diverged"]), np.isnan(ref["t_diverged"]))
            )
            flagged = bool(out["diverged"].any() or out["overflow"].any())
            ok &= dev <= CHECK_RTOL and cross <= CROSS_RTOL and same_flags and not flagged
            report["spec_max_rel"].setdefault(name, []).append(dev)
            report["cross_max_rel_vs_numba_serial"].setdefault(name, []).append(cross)
            if verbose:
                vals = ", ".join(f"{k}={out[k][0]:.7g}" for k in expected)
                print(
                    f"[{label}] {name}: {vals}; max rel dev vs SPEC {dev:.2e}, "
                    f"vs numba_serial {cross:.2e}",
                    file=sys.stderr,
                )
    fd = derivative_self_test()
    ok &= fd <= 1e-6
    report["derivative_fd_max_rel"] = fd
    if verbose:
        print(f"closed-form derivatives vs central differences: max rel {fd:.2e}", file=sys.stderr)
        print(json.dumps({"check": "pass" if ok else "FAIL", **report}), file=sys.stderr)
    return bool(ok)


def m2_grid(points: int) -> dict[str, np.ndarray]:
    """The benchmark grid: plant.m2 from 0.5 to 2.0 kg, everything else at the preset."""
    return {"m2": np.linspace(0.5, 2.0, points)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=64, help="grid points (m2 0.5..2.0)")
    parser.add_argument("--t-end", type=float, default=1.0, help="simulated seconds")
    parser.add_argument(
        "--forms", default="serial,parallel", help="comma-separated forms to time: serial, parallel"
    )
    parser.add_argument("--repeats", type=int, default=3, help="time the best of this many")
    parser.add_argument(
        "--check", action="store_true", help="run the SPEC §6 check and exit 1 on mismatch"
    )
    args = parser.parse_args(argv)
    forms = {"serial": simulate_serial, "parallel": simulate_parallel}
    if args.check:
        return 0 if run_check() else 1
    plant = m2_grid(args.points)
    n_cycles = int(round(args.t_end / DEFAULT_SETTINGS["simulation.dt"]))
    result = {
        "implementation": "numba_reference",
        "points": args.points,
        "t_end": args.t_end,
        "cycles": n_cycles,
        "repeats": args.repeats,
        "threads": numba.get_num_threads(),
        "forms": {},
    }
    for name in args.forms.split(","):
        fn = forms[name]
        t0 = time.perf_counter()
        fn(m2_grid(2), 0.01)  # compile (first call) on a tiny grid, timed apart
        compile_s = time.perf_counter() - t0
        best = math.inf
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            fn(plant, args.t_end)
            best = min(best, time.perf_counter() - t0)
        result["forms"][name] = {
            "compile_seconds": compile_s,
            "seconds": best,
            "cycles_per_second": args.points * n_cycles / best,
        }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
