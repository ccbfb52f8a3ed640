"""The closed loop over all control cycles: ``lax.scan`` of :func:`control_cycle`.

Summaries are reduced inside the scan carry, so a summary-only run (what a sweep uses)
stores nothing per cycle. With ``traces=True`` the per-cycle signals come out too.

Divergence (SPEC §4): at the first cycle n whose end state, force or deformed response is
not finite, or whose |e0| exceeds ``simulation.error_limit``, the controller and plant carry
freezes. Summaries cover the cycles before n; traces hold NaN from cycle n on.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from fpijax.plants import two_mass_closed as closed_form
from fpijax import _kinematic as kinematic
from fpijax import _nominal as nominal_mod
from fpijax._cycle import ControllerMemory, control_cycle, initial_memory
from fpijax._names import TRACE_NAMES
from fpijax._params import RunParams, Static
from fpijax.plants.two_mass import PlantState, elongations, spring1_force, spring2_force, vector_field
from fpijax._rk4 import rk4


class Accumulators(NamedTuple):
    """Running reductions over the counted cycles (t_n ≥ t_skip, before divergence)."""

    count: jnp.ndarray
    sigma_d_sq: jnp.ndarray
    sigma_d_max: jnp.ndarray
    sigma_q_sq: jnp.ndarray
    sigma_q_max: jnp.ndarray
    error_sq: jnp.ndarray
    error_max: jnp.ndarray
    force_max: jnp.ndarray
    phi_max: jnp.ndarray
    overflow: jnp.ndarray
    diverged: jnp.ndarray
    t_diverged: jnp.ndarray


class LoopCarry(NamedTuple):
    memory: ControllerMemory
    nominal_state: tuple  # van der Pol (x, x') (NominalState)
    acc: Accumulators


def equilibrium_elongation(target_force, p, iterations: int = 60):
    """Δ1* with F1(Δ1*) = target_force (N), by Newton's method from target/k1 (SPEC §1).

    F1 is strictly increasing, so Newton converges; a fixed count keeps it jit- and
    vmap-friendly (it reaches rounding level within a handful of iterations).
    """
    f = lambda d: spring1_force(d, p) - target_force  # noqa: E731
    df = jax.grad(f)

    def step(d, _):
        return d - f(d) / df(d), None

    d, _ = jax.lax.scan(step, target_force / p.k1, None, length=iterations)
    return d


def initial_state(params: RunParams):
    """s_0 on the nominal trajectory (SPEC §1), with ``initial.*`` overrides applied."""
    pl, no = params.plant, params.nominal
    q2 = pl.l2 + no.shift + no.x0
    v = no.v0
    d1 = equilibrium_elongation(spring2_force(q2 - pl.l2, pl), pl)
    default = (q2 + pl.l1 + d1, q2, v, v)
    given = params.initial
    return PlantState(*(jnp.where(jnp.isnan(given[i]), default[i], given[i]) for i in range(4)))


def _zero_acc(dtype) -> Accumulators:
    z = jnp.zeros((), dtype)
    neg = jnp.full((), -jnp.inf, dtype)
    return Accumulators(
        count=jnp.zeros((), jnp.int32),
        sigma_d_sq=z,
        sigma_d_max=neg,
        sigma_q_sq=z,
        sigma_q_max=neg,
        error_sq=z,
        error_max=neg,
        force_max=neg,
        phi_max=neg,
        overflow=jnp.zeros((), jnp.int32),
        diverged=jnp.zeros((), bool),
        t_diverged=jnp.full((), jnp.nan, dtype),
    )


def _accumulate(acc: Accumulators, rec, counted, diverging, t) -> Accumulators:
    def add(total, x):
        return jnp.where(counted, total + x * x, total)

    def top(best, x):
        return jnp.where(counted, jnp.maximum(best, jnp.abs(x)), best)

    newly = diverging & ~acc.diverged
    return Accumulators(
        count=acc.count + counted.astype(jnp.int32),
        sigma_d_sq=add(acc.sigma_d_sq, rec.sigma_d),
        sigma_d_max=top(acc.sigma_d_max, rec.sigma_d),
        sigma_q_sq=add(acc.sigma_q_sq, rec.sigma_q),
        sigma_q_max=top(acc.sigma_q_max, rec.sigma_q),
        error_sq=add(acc.error_sq, rec.error),
        error_max=top(acc.error_max, rec.error),
        force_max=top(acc.force_max, rec.force),
        phi_max=top(acc.phi_max, rec.phi),
        overflow=acc.overflow + (counted & rec.overflow).astype(jnp.int32),
        diverged=acc.diverged | diverging,
        t_diverged=jnp.where(newly, t, acc.t_diverged),
    )


def finalize(acc: Accumulators) -> dict:
    """Accumulators → SPEC's summary names. Statistics over no cycles are NaN."""
    n = acc.count
    some = n > 0
    nf = jnp.where(some, n, 1).astype(acc.sigma_d_sq.dtype)

    def rms(sq):
        # Double where: √ has an infinite derivative at 0, whose tangent would be NaN.
        positive = some & (sq > 0)
        root = jnp.sqrt(jnp.where(positive, sq / nf, 1.0))
        return jnp.where(positive, root, jnp.where(some, 0.0, jnp.nan))

    def mx(m):
        return jnp.where(some, m, jnp.nan)

    return {
        "sigma_d_max": mx(acc.sigma_d_max),
        "sigma_d_rms": rms(acc.sigma_d_sq),
        "sigma_q_max": mx(acc.sigma_q_max),
        "sigma_q_rms": rms(acc.sigma_q_sq),
        "error_max": mx(acc.error_max),
        "error_rms": rms(acc.error_sq),
        "force_max": mx(acc.force_max),
        "phi_max": mx(acc.phi_max),
        "overflow": acc.overflow,
        "diverged": acc.diverged,
        "t_diverged": acc.t_diverged,
    }


def _all_finite(*trees):
    leaves = jax.tree.leaves(trees)
    finite = jnp.isfinite(leaves[0])
    for leaf in leaves[1:]:
        finite = finite & jnp.isfinite(leaf)
    return finite


def closed_loop(params: RunParams, static: Static, traces: bool = False):
    """Run the closed loop for ``static.n_cycles`` cycles.

    Returns ``(summary, traces)``: summary maps SPEC §4's names to scalars; traces maps
    TRACE_NAMES to arrays of shape (n_cycles,), or is None when ``traces`` is False.
    Pure and unjitted: callers jit (and vmap) it.
    """
    dt = params.simulation.dt
    dtype = params.plant.m1.dtype
    coeffs = kinematic.coefficients(params.controller.lambdas)
    s0 = initial_state(params)
    l2 = params.plant.l2
    nominal_step = lambda z: rk4(  # noqa: E731
        lambda x: nominal_mod.vector_field(x, params.nominal), z, dt, static.substeps
    )

    def step(carry: LoopCarry, n):
        t = n * dt
        x, *higher = closed_form.nominal_chain(carry.nominal_state, params.nominal)
        nominal = (l2 + params.nominal.shift + x, *higher)
        memory, rec = control_cycle(carry.memory, nominal, n, coeffs, params, static)
        diverging = ~_all_finite(memory.state, rec.force, rec.r_def) | (
            jnp.abs(rec.error) > params.simulation.error_limit
        )
        frozen = carry.acc.diverged | diverging
        counted = ~frozen & (t >= params.simulation.t_skip)
        acc = _accumulate(carry.acc, rec, counted, diverging, t)
        memory = jax.tree.map(lambda new, old: jnp.where(frozen, old, new), memory, carry.memory)
        out = None
        if traces:
            s = carry.memory.state
            signals = dict(
                q1=s.q1,
                q2=s.q2,
                v1=s.v1,
                v2=s.v2,
                error=rec.error,
                force=rec.force,
                r_des=rec.r_des,
                r_def=rec.r_def,
                r_real=rec.r_real,
                sigma_d=rec.sigma_d,
                sigma_q=rec.sigma_q,
                phi=rec.phi,
                spring1_elongation=elongations(s, params.plant)[0],
            )
            out = {k: jnp.where(frozen, jnp.nan, v) for k, v in signals.items()}
            out["t"] = t
            out["q2_nominal"] = nominal[0]
            out["v2_nominal"] = nominal[1]
        return LoopCarry(memory, nominal_step(carry.nominal_state), acc), out

    carry0 = LoopCarry(
        initial_memory(s0, params), nominal_mod.initial_state(params.nominal), _zero_acc(dtype)
    )
    cycles = jnp.arange(static.n_cycles)
    carry, out = jax.lax.scan(step, carry0, cycles)
    summary = finalize(carry.acc)
    if not traces:
        return summary, None
    free = free_motion(s0, params, static)
    out["q1_free"], out["q2_free"] = free.q1, free.q2
    return summary, {k: out[k] for k in TRACE_NAMES}


def free_motion(s0, params: RunParams, static: Static):
    """The exact plant's motion under Q ≡ 0 from s0, sampled at t_n (a PlantState of arrays
    of shape (n_cycles,))."""
    zero = jnp.zeros((), s0.q1.dtype)

    def step(s, _):
        return rk4(
            lambda x: vector_field(x, zero, params.plant), s, params.simulation.dt, static.substeps
        ), s

    _, states = jax.lax.scan(step, s0, None, length=static.n_cycles)
    return states


@partial(jax.jit, static_argnames=("static", "traces"))
def closed_loop_jit(params: RunParams, static: Static, traces: bool = False):
    """Jitted :func:`closed_loop` for one parameter set."""
    return closed_loop(params, static, traces)
