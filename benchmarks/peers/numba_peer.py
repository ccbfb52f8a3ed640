"""A fast Numba peer of fpijax's two-mass loop: exactly its work, as fast as honest code allows.

Written from SPEC.md (§1–§4), independent of fpijax (it shares only the settings parser of
``c_reference.py``). It does all of fpijax's work per point and cycle: the measurement
carried from the previous cycle's end, the kinematic block, the rotation in angle
coordinates, the model's force need, RK4 of the plant in substeps, the realized response,
σ_d and σ_q, every summary, the overflow count and the divergence freeze. What it shares
across points is what fpijax shares across a chunk: the nominal trajectory, computed once
per call (:func:`nominal_table`).

Where it is faster than a plain scalar transcription of SPEC:

- the nominal derivatives are read from that table instead of recomputed per point;
- ∠_D of two scalars is |θ(a) − θ(b)| with θ = arcsin(x/D), which SPEC §4's
  2·atan2(|â − b̂|, |â + b̂|) equals for scalar signals; θ(r_real,n), θ(r_def,n) are computed
  once and carried as the law's memory (3 + 2 arcsin per cycle, not 3 + 2·(hypot, atan2));
- q2'''(s_n, Q_n) is the carried q2'''(s_n, Q_{n−1}) plus b1/(m1·m2)·(Q_n − Q_{n−1}) (it is
  affine in the held force), so each cycle evaluates the output chain once;
- ``prange`` over points, each point's loop in registers.

``fastmath``: only the LLVM flags that keep every summary within 1e-12 of fpijax's
(tests/test_peers.py): ``FASTMATH`` = nsz, arcp, contract. 'contract' (FMA) is what XLA's
CPU backend does too (error_rms then agrees exactly, against 7e-13 without it); adding
'reassoc' is 20 % faster but moves phi_max of an early transient by 1.3e-11; 'nnan' and
'ninf' would let LLVM fold the divergence test away; 'afn' gained nothing. Measured serial
(CPU seconds, shared machine): 3.8 M cycles/s without fastmath, 4.5 M with these flags,
5.4 M with reassoc added.

    python benchmarks/peers/numba_peer.py --points 4096 --t-end 1
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from c_reference import FLOAT_SUMMARIES, prepare  # noqa: E402  (the settings parser only)

#: LLVM fast-math flags that leave the summaries within 1e-12 of fpijax's (see the docstring).
FASTMATH = {"nsz", "arcp", "contract"}
if os.environ.get("NUMBA_PEER_FASTMATH") is not None:  # for measuring the choice
    FASTMATH = set(filter(None, os.environ["NUMBA_PEER_FASTMATH"].split(",")))
CLIP = 1.0 - 1.0e-12
M1, M2, K1, K2, KC, K6, EPS, L1, L2, B1, B2 = range(11)

_opts = dict(cache=False, error_model="numpy", fastmath=FASTMATH)


@numba.njit(**_opts)
def _theta(x, D):
    """(arcsin(x/D) after the clip, whether it clipped)."""
    if abs(x) >= D:
        return math.asin(math.copysign(CLIP * D, x) / D), True
    return math.asin(x / D), False


@numba.njit(**_opts)
def _spring(d, k1, dk, k6, eps2):
    """F1 and F1' at elongation d."""
    r = math.sqrt(d * d + eps2)
    sig = 0.5 * (d - r)
    dsig = 0.5 * (1.0 - d / r)
    s2 = sig * sig
    s4 = s2 * s2
    return k1 * d + dk * sig - k6 * s4 * sig * sig, k1 + dk * dsig - 6.0 * k6 * s4 * sig * dsig


@numba.njit(**_opts)
def _force(d, k1, dk, k6, eps2):
    sig = 0.5 * (d - math.sqrt(d * d + eps2))
    s2 = sig * sig
    return k1 * d + dk * sig - k6 * (s2 * s2 * s2)


@numba.njit(**_opts)
def nominal_table(nom, dt, substeps, n_cycles):
    """(n_cycles, 5): x, x', x'', x''', x'''' of the van der Pol oscillator at t_n (RK4)."""
    m, k, a2, mu = nom[0], nom[1], nom[2] * nom[2], nom[3]
    x, v = nom[4], nom[5]
    out = np.empty((n_cycles, 5))
    h = dt / substeps
    for n in range(n_cycles):
        gap = x * x - a2
        acc = -(mu * gap * v + k * x) / m
        jerk = -(mu * (2.0 * x * v * v + gap * acc) + k * v) / m
        snap = -(mu * (2.0 * v * v * v + 6.0 * x * v * acc + gap * jerk) + k * acc) / m
        out[n, 0], out[n, 1], out[n, 2], out[n, 3], out[n, 4] = x, v, acc, jerk, snap
        for _ in range(substeps):
            a1 = -(mu * (x * x - a2) * v + k * x) / m
            xa, va = x + 0.5 * h * v, v + 0.5 * h * a1
            a2_ = -(mu * (xa * xa - a2) * va + k * xa) / m
            xb, vb = x + 0.5 * h * va, v + 0.5 * h * a2_
            a3 = -(mu * (xb * xb - a2) * vb + k * xb) / m
            xc, vc = x + h * vb, v + h * a3
            a4 = -(mu * (xc * xc - a2) * vc + k * xc) / m
            x = x + (h / 6.0) * (v + 2.0 * va + 2.0 * vb + vc)
            v = v + (h / 6.0) * (a1 + 2.0 * a2_ + 2.0 * a3 + a4)
    return out


@numba.njit(**_opts)
def _point(p, mdl, shift, nomtab, c, ctrl, substeps, adaptive, average, fout, iout, i):
    dt, lam, D, Dq = ctrl[0], ctrl[1], ctrl[2], ctrl[3]
    start, elim, t_skip = int(ctrl[4]), ctrl[5], ctrl[6]
    c4, c3, c2, c1, c0 = c[0], c[1], c[2], c[3], c[4]
    m1, m2, k1, k2, kc, k6, eps, l1, l2, b1, b2 = (
        p[M1],
        p[M2],
        p[K1],
        p[K2],
        p[KC],
        p[K6],
        p[EPS],
        p[L1],
        p[L2],
        p[B1],
        p[B2],
    )
    dk, eps2 = kc - k1, eps * eps
    mm1, mm2, mk1, mk2 = mdl[0], mdl[1], mdl[2], mdl[3]
    mdk, mk6, meps, ml1, ml2 = mdl[4] - mdl[2], mdl[5], mdl[6], mdl[7], mdl[8]
    meps2 = meps * meps
    slope_q = b1 / (m1 * m2)  # d q2''' / dQ
    h = dt / substeps

    # Initial state (SPEC §1): Newton for F1(Δ) = F2(q2 − l2) from F2/k1, 60 steps.
    q2 = l2 + shift + nomtab[0, 0]
    target = k2 * (q2 - l2)
    d = target / k1
    for _ in range(60):
        f, df = _spring(d, k1, dk, k6, eps2)
        d = d - (f - target) / df
    q1 = q2 + l1 + d
    v1 = v2 = nomtab[0, 1]
    # Measurement at s_0 under Q_{-1} = 0.
    f, df = _spring(q1 - q2 - l1, k1, dk, k6, eps2)
    w = v1 - v2
    a1 = (0.0 - f - b1 * w) / m1
    y2 = (f + b1 * w - k2 * (q2 - l2) - b2 * v2) / m2
    y3 = (df * w + b1 * (a1 - y2) - k2 * v2 - b2 * y2) / m2
    Qp = 0.0
    E = 0.0
    thr = thf = 0.0
    clipped = False
    cnt = ovf = 0
    sd_sq = sq_sq = e_sq = 0.0
    sd_mx = sq_mx = e_mx = f_mx = ph_mx = 0.0
    diverged = False
    t_div = math.nan
    for n in range(nomtab.shape[0]):
        t = n * dt
        e0 = (l2 + shift + nomtab[n, 0]) - q2
        e1 = nomtab[n, 1] - v2
        e2 = nomtab[n, 2] - y2
        e3 = nomtab[n, 3] - y3
        rdes = nomtab[n, 4] + c4 * e3 + c3 * e2 + c2 * e1 + c1 * e0 + c0 * E
        over = False
        phi = 0.0
        rdef = rdes
        if adaptive and n >= start:
            thdes, odes = _theta(rdes, D)
            phi = thdes - thr
            rdef = D * math.sin(thf + lam * phi)
            over = odes or clipped
        # Force need of the frictionless model.
        dm = q1 - q2 - ml1
        w = v1 - v2
        r = math.sqrt(dm * dm + meps2)
        sig = 0.5 * (dm - r)
        dsig = 0.5 * (1.0 - dm / r)
        ddsig = -0.5 * meps * meps / (r * r * r)
        s2_ = sig * sig
        s4 = s2_ * s2_
        fm = mk1 * dm + mdk * sig - mk6 * s4 * sig * sig
        dfm = mk1 + mdk * dsig - 6.0 * mk6 * s4 * sig * dsig
        ddfm = mdk * ddsig - 6.0 * mk6 * s4 * (5.0 * dsig * dsig + sig * ddsig)
        acc2 = (fm - mk2 * (q2 - ml2)) / mm2
        na = fm + mm1 * (acc2 + (mk2 * acc2 - ddfm * w * w) / dfm)
        nb = mm1 * mm2 / dfm
        Q = na + nb * rdef
        # Plant RK4 under the held Q.
        s1, s2, s3, s4v = q1, q2, v1, v2
        for _ in range(substeps):
            fl = _force(s1 - s2 - l1, k1, dk, k6, eps2) + b1 * (s3 - s4v)
            ka1 = (Q - fl) / m1
            ka2 = (fl - k2 * (s2 - l2) - b2 * s4v) / m2
            p1, p2 = s1 + 0.5 * h * s3, s2 + 0.5 * h * s4v
            w1, w2 = s3 + 0.5 * h * ka1, s4v + 0.5 * h * ka2
            fl = _force(p1 - p2 - l1, k1, dk, k6, eps2) + b1 * (w1 - w2)
            kb1 = (Q - fl) / m1
            kb2 = (fl - k2 * (p2 - l2) - b2 * w2) / m2
            r1, r2 = s1 + 0.5 * h * w1, s2 + 0.5 * h * w2
            u1, u2 = s3 + 0.5 * h * kb1, s4v + 0.5 * h * kb2
            fl = _force(r1 - r2 - l1, k1, dk, k6, eps2) + b1 * (u1 - u2)
            kc1 = (Q - fl) / m1
            kc2 = (fl - k2 * (r2 - l2) - b2 * u2) / m2
            z1, z2 = s1 + h * u1, s2 + h * u2
            o1, o2 = s3 + h * kc1, s4v + h * kc2
            fl = _force(z1 - z2 - l1, k1, dk, k6, eps2) + b1 * (o1 - o2)
            kd1 = (Q - fl) / m1
            kd2 = (fl - k2 * (z2 - l2) - b2 * o2) / m2
            s1 = s1 + (h / 6.0) * (s3 + 2.0 * w1 + 2.0 * u1 + o1)
            s2 = s2 + (h / 6.0) * (s4v + 2.0 * w2 + 2.0 * u2 + o2)
            s3n = s3 + (h / 6.0) * (ka1 + 2.0 * kb1 + 2.0 * kc1 + kd1)
            s4n = s4v + (h / 6.0) * (ka2 + 2.0 * kb2 + 2.0 * kc2 + kd2)
            s3, s4v = s3n, s4n
        # Measurement at s_{n+1} under Q_n; realized response.
        f, df = _spring(s1 - s2 - l1, k1, dk, k6, eps2)
        w = s3 - s4v
        a1 = (Q - f - b1 * w) / m1
        y2n = (f + b1 * w - k2 * (s2 - l2) - b2 * s4v) / m2
        y3n = (df * w + b1 * (a1 - y2n) - k2 * s4v - b2 * y2n) / m2
        if average:
            rreal = (y3n - (y3 + slope_q * (Q - Qp))) / dt
        else:  # q2'''' at (s_n, Q_n)
            dd = q1 - q2 - l1
            ww = v1 - v2
            rr = math.sqrt(dd * dd + eps2)
            sg = 0.5 * (dd - rr)
            dsg = 0.5 * (1.0 - dd / rr)
            ddsg = -0.5 * eps * eps / (rr * rr * rr)
            g2 = sg * sg
            g4 = g2 * g2
            F = k1 * dd + dk * sg - k6 * g4 * sg * sg
            dF = k1 + dk * dsg - 6.0 * k6 * g4 * sg * dsg
            ddF = dk * ddsg - 6.0 * k6 * g4 * (5.0 * dsg * dsg + sg * ddsg)
            A1 = (Q - F - b1 * ww) / m1
            A2 = (F + b1 * ww - k2 * (q2 - l2) - b2 * v2) / m2
            dw = A1 - A2
            J2 = (dF * ww + b1 * dw - k2 * v2 - b2 * A2) / m2
            ddw = (-dF * ww - b1 * dw) / m1 - J2
            rreal = (ddF * ww * ww + dF * dw + b1 * ddw - k2 * A2 - b2 * J2) / m2
        threal, oreal = _theta(rreal, D)
        thdef, odef = _theta(rdef, D)
        sd = abs(threal - thdef)
        sq = abs(_theta(Q, Dq)[0] - _theta(na + nb * rreal, Dq)[0])
        finite = (
            math.isfinite(s1)
            and math.isfinite(s2)
            and math.isfinite(s3)
            and math.isfinite(s4v)
            and math.isfinite(Q)
            and math.isfinite(rdef)
        )
        if not (finite and not abs(e0) > elim):
            diverged = True  # the carry freezes; later cycles change nothing
            t_div = t
            break
        if t >= t_skip:
            cnt += 1
            if over:
                ovf += 1
            sd_sq += sd * sd
            sq_sq += sq * sq
            e_sq += e0 * e0
            sd_mx = max(sd_mx, sd)
            sq_mx = max(sq_mx, sq)
            e_mx = max(e_mx, abs(e0))
            f_mx = max(f_mx, abs(Q))
            ph_mx = max(ph_mx, abs(phi))
        q1, q2, v1, v2 = s1, s2, s3, s4v
        Qp = Q
        y2, y3 = y2n, y3n
        E = E + dt * e0
        thr, thf = threal, thdef
        clipped = oreal or odef
    if cnt > 0:
        fout[0, i] = sd_mx
        fout[1, i] = math.sqrt(sd_sq / cnt)
        fout[2, i] = sq_mx
        fout[3, i] = math.sqrt(sq_sq / cnt)
        fout[4, i] = e_mx
        fout[5, i] = math.sqrt(e_sq / cnt)
        fout[6, i] = f_mx
        fout[7, i] = ph_mx
    else:
        for j in range(8):
            fout[j, i] = math.nan
    fout[8, i] = t_div
    iout[0, i] = ovf
    iout[1, i] = 1 if diverged else 0


@numba.njit(parallel=True, **_opts)
def _parallel(table, mdl, shift, nomtab, c, ctrl, substeps, adaptive, average, fout, iout):
    p = np.ascontiguousarray(table.T)
    for i in numba.prange(p.shape[0]):
        _point(p[i], mdl, shift, nomtab, c, ctrl, substeps, adaptive, average, fout, iout, i)


@numba.njit(**_opts)
def _serial(table, mdl, shift, nomtab, c, ctrl, substeps, adaptive, average, fout, iout):
    p = np.ascontiguousarray(table.T)
    for i in range(p.shape[0]):
        _point(p[i], mdl, shift, nomtab, c, ctrl, substeps, adaptive, average, fout, iout, i)


def simulate(
    plant: dict,
    t_end: float,
    adaptive: bool = True,
    *,
    settings: dict | None = None,
    parallel: bool = True,
) -> dict[str, np.ndarray]:
    """Summaries of the grid ``plant`` (SPEC §1 keys → 1-D arrays of one length P), with
    ``numba.prange`` over points (``parallel``) or one after another."""
    table, model, nominal, c, ctrl, substeps, start = prepare(plant, settings)
    P = table.shape[1]
    n_cycles = int(round(t_end / ctrl[0]))
    nomtab = nominal_table(nominal, ctrl[0], substeps, n_cycles)
    fout = np.empty((len(FLOAT_SUMMARIES), P))
    iout = np.zeros((2, P), dtype=np.int64)
    kernel = _parallel if parallel else _serial
    kernel(
        table, model, nominal[6], nomtab, c, ctrl, substeps, bool(adaptive), not start, fout, iout
    )
    out = {k: fout[j].copy() for j, k in enumerate(FLOAT_SUMMARIES)}
    out["overflow"] = iout[0].copy()
    out["diverged"] = iout[1].astype(bool)
    return out


def time_grid(points: int, t_end: float, parallel: bool = True, repeats: int = 3) -> dict:
    grid = {"m2": np.linspace(0.5, 2.0, points)}
    simulate(grid, 0.01, parallel=parallel)  # compile outside the timing
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(grid, t_end, parallel=parallel)
        runs.append(time.perf_counter() - t0)
    cycles = int(round(t_end / 1e-3))
    return {
        "points": points,
        "cycles": cycles,
        "parallel": parallel,
        "threads": numba.get_num_threads() if parallel else 1,
        "run_seconds": runs,
        "cycles_per_second": points * cycles / min(runs),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=4096)
    parser.add_argument("--t-end", type=float, default=1.0)
    parser.add_argument("--serial", action="store_true")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    print(json.dumps(time_grid(args.points, args.t_end, not args.serial, args.repeats)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
