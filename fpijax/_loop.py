"""The closed loop over all control cycles: ``lax.scan`` of :func:`control_cycle`.

Summaries are reduced inside the scan carry, so a summary-only run (what a sweep uses)
stores nothing per cycle. With ``traces=True`` the per-cycle signals come out too.

Divergence (docs/method.md): at the first cycle n whose end state, force or deformed response
is not finite, or whose max_i |e0,i| exceeds ``simulation.error_limit``, the point's carry
freezes. Summaries cover the cycles before n; traces hold NaN from cycle n on. What freezes
is everything an output reads: the accumulators (``counted`` is False from cycle n on,
``diverged`` latches, ``t_diverged`` is set once) and the traces (masked). The controller and
plant memory of a diverged point is left to run on: nothing reads it any more, so a freezing
select of each of its components would change no output and only cost kernels (see
docs/notes/perf.md, _loop.py, no_freeze). Forward-mode tangents (sensitivity, identify) stay
clean: the accumulators' ``where`` selects tangents too. For scalar signals (m = 1) the test
checks the end state and Q only: Q = a + b·r_def is not finite whenever r_def is not
(a + b·±inf is ±inf or NaN, b·NaN is NaN), so testing r_def too would change no outcome and
only cost a copy of the deformation's polynomials (see docs/notes/perf.md, _loop.py, finite_q).
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from fpijax._cycle import Controller, ControllerMemory, control_cycle, initial_memory
from fpijax._form import model_plant, state_picker
from fpijax._law import bind
from fpijax._lie import derivations
from fpijax._metrics import safe_norm
from fpijax._names import trace_names
from fpijax._params import RunParams, Static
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
    mismatch_max: jnp.ndarray  # max |r_real − r_def| (unit of y^(r))
    demand_max: jnp.ndarray  # max |y_N^(r)|, what the task demands (unit of y^(r))
    overflow: jnp.ndarray
    overflow_q: jnp.ndarray
    diverged: jnp.ndarray
    t_diverged: jnp.ndarray


class LoopCarry(NamedTuple):
    """What ``lax.scan`` carries from one cycle to the next."""

    memory: ControllerMemory
    nominal_state: Any  # the nominal's carry (van der Pol (x, x'); () otherwise)
    acc: Accumulators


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
        mismatch_max=neg,
        demand_max=neg,
        overflow=jnp.zeros((), jnp.int32),
        overflow_q=jnp.zeros((), jnp.int32),
        diverged=jnp.zeros((), bool),
        t_diverged=jnp.full((), jnp.nan, dtype),
    )


def _batched_like(params, tree):
    """``tree``, unchanged in value, batched under vmap wherever any leaf of ``params`` is.

    ``select(flag, x, x)`` is x whatever the flag, but carries the flag's batch axis; the
    flag gathers every leaf's (p ≠ p). Written in lax, which traces faster than jnp here
    (see docs/notes/perf.md, _loop.py)."""
    flag = None
    for p in jax.tree.leaves(params):  # an unbatched leaf adds scalar ops only
        p = jnp.asarray(p)
        f = lax.ne(p, p)
        if f.ndim:
            f = lax.reduce_or(f, tuple(range(f.ndim)))
        flag = f if flag is None else lax.bitwise_or(flag, f)
    if flag is None:
        return tree
    return jax.tree.map(lambda x: lax.select(lax.broadcast(flag, jnp.shape(x)), x, x), tree)


def _largest(x):
    """max_i |x_i| of an m-vector signal (|x| for a scalar)."""
    return jnp.max(jnp.abs(x)) if jnp.ndim(x) else jnp.abs(x)


def _norm(x):
    """Euclidean norm of an m-vector signal (|x| for a scalar), NaN-free in its tangent at 0."""
    return safe_norm(x) if jnp.ndim(x) else jnp.abs(x)


def _accumulate(acc: Accumulators, rec, error, demand, counted, diverging, t) -> Accumulators:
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
        error_sq=add(acc.error_sq, error),
        error_max=top(acc.error_max, error),
        force_max=top(acc.force_max, _largest(rec.force)),
        phi_max=top(acc.phi_max, rec.phi),
        mismatch_max=top(acc.mismatch_max, _norm(rec.r_real - rec.r_def)),
        demand_max=top(acc.demand_max, demand),
        overflow=acc.overflow + (counted & rec.overflow).astype(jnp.int32),
        overflow_q=acc.overflow_q + (counted & rec.overflow_q).astype(jnp.int32),
        diverged=acc.diverged | diverging,
        t_diverged=jnp.where(newly, t, acc.t_diverged),
    )


def finalize(acc: Accumulators) -> dict:
    """The run's summaries from its accumulators.

    **Arguments:**

    - `acc`: the :class:`Accumulators` after the last cycle.

    **Returns:**

    A dict from the summary names of docs/method.md (``SUMMARY_NAMES``) to scalars in their
    units; statistics over no counted cycle are NaN.
    """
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

    # A nominal whose r-th derivative is 0 on every counted cycle (a constant setpoint)
    # demands nothing to compare with: mismatch_rel is NaN there (docs/method.md).
    demanding = some & (acc.demand_max > 0)
    mismatch_rel = jnp.where(
        demanding, acc.mismatch_max / jnp.where(demanding, acc.demand_max, 1.0), jnp.nan
    )

    return {
        "sigma_d_max": mx(acc.sigma_d_max),
        "sigma_d_rms": rms(acc.sigma_d_sq),
        "sigma_q_max": mx(acc.sigma_q_max),
        "sigma_q_rms": rms(acc.sigma_q_sq),
        "error_max": mx(acc.error_max),
        "error_rms": rms(acc.error_sq),
        "force_max": mx(acc.force_max),
        "phi_max": mx(acc.phi_max),
        "mismatch_max": mx(acc.mismatch_max),
        "mismatch_rel": mismatch_rel,
        "overflow": acc.overflow,
        "overflow_q": acc.overflow_q,
        "diverged": acc.diverged,
        "t_diverged": acc.t_diverged,
    }


def _all_finite(*trees):
    leaves = jax.tree.leaves(trees)
    finite = jnp.all(jnp.isfinite(leaves[0]))
    for leaf in leaves[1:]:
        finite = finite & jnp.all(jnp.isfinite(leaf))
    return finite


def _nominal_chain(kind, params: RunParams, static: Static):
    """carry, t ↦ (y_N, …, y_N^(r)) at t, each of the signal's shape."""
    plant = static.plant
    offset = kind.plant_offset(plant, params.plant)
    m = plant.inputs

    def chain(carry, t):
        values = kind.chain(carry, t, params.nominal, plant.order, offset)
        if m > 1:
            values = tuple(jnp.broadcast_to(v, (m,)) for v in values)
        return values

    return chain


def initial_state(params: RunParams, static: Static, nominal0) -> tuple:
    """The plant's initial state s_0.

    **Arguments:**

    - `params`: the run's :class:`~fpijax._params.RunParams`.
    - `static`: its :class:`~fpijax._params.Static`.
    - `nominal0`: (y_N, …, y_N^(r)) at t = 0.

    **Returns:**

    s_0 by the plant's ``initial_state`` rule (docs/method.md), with the ``initial.*``
    overrides applied (NaN keeps a component): a tuple of scalars, one per state.
    """
    default = static.plant.initial_state(nominal0, params.plant)
    given = params.initial
    return tuple(
        jnp.where(jnp.isnan(given[i]), default[i], given[i]) for i in range(len(default))
    )


def closed_loop(params: RunParams, static: Static, traces: bool = False):
    """Run the closed loop of one parameter set for ``static.n_cycles`` cycles.

    Pure and unjitted: callers jit (and vmap) it.

    **Arguments:**

    - `params`: the :class:`~fpijax._params.RunParams` (arrays: what a sweep may vary).
    - `static`: the :class:`~fpijax._params.Static` (hashable: the declarations, the cycle
        and substep counts, the response mode).
    - `traces`: also return the per-cycle signals (a Python bool: static).

    **Returns:**

    ``(summary, traces)``: summary maps docs/method.md's names to scalars; traces maps
    :func:`~fpijax._names.trace_names` to arrays with a leading axis of n_cycles (NaN from
    a divergence on), or is None when ``traces`` is False.
    """
    plant = static.plant
    kind = static.nominal
    law = static.law
    kinematic = static.kinematic
    ops = derivations(plant, static.closed_form)
    model = model_plant(static)
    if model is not plant:  # a model form: Q̂ from its declaration, states by name
        pick, need = state_picker(plant, model), derivations(model, static.closed_form).force_need
        ops = ops._replace(force_need=lambda s, p: need(pick(s), p))
    dt = params.simulation.dt
    dtype = params.simulation.dt.dtype
    r, m = plant.order, plant.inputs
    zero_signal = jnp.zeros((), dtype) if m == 1 else jnp.zeros((m,), dtype)
    ctrl = params.controller
    controller = Controller(
        kinematic=kinematic,
        aux=kinematic.prepare(bind(kinematic, ctrl.kinematic, ctrl), r),
        law=law,
        p=bind(law, ctrl.law, ctrl),
    )
    nominal_chain = _nominal_chain(kind, params, static)
    nominal_carry0 = kind.init(params.nominal)
    s0 = initial_state(params, static, nominal_chain(nominal_carry0, jnp.zeros((), dtype)))

    def step(carry: LoopCarry, n):
        t = n * dt
        nominal = nominal_chain(carry.nominal_state, t)
        memory, rec = control_cycle(carry.memory, nominal, n, controller, params, static, ops)
        error = _largest(rec.error)
        checked = (memory.state, rec.force) if m == 1 else (memory.state, rec.force, rec.r_def)
        diverging = ~_all_finite(*checked) | (error > params.simulation.error_limit)
        frozen = carry.acc.diverged | diverging
        counted = ~frozen & (t >= params.simulation.t_skip)
        acc = _accumulate(carry.acc, rec, error, _norm(nominal[r]), counted, diverging, t)
        out = None
        if traces:
            s = carry.memory.state
            signals = dict(zip(plant.states, s))
            signals.update(rec._asdict())
            signals["r_clipped"] = signals.pop("overflow")
            signals["q_clipped"] = signals.pop("overflow_q")
            if plant.output_traces:  # outputs that are no state (a BIS index, say)
                y = plant.output(s, params.plant)
                signals.update({o: y if m == 1 else y[i] for i, o in
                                enumerate(plant.outputs) if o in plant.output_traces})
            signals.update({name: fn(s, params.plant) for name, fn in plant.traces.items()})
            out = {k: jnp.where(frozen, jnp.nan, v) for k, v in signals.items()}
            out["t"] = t
            for i, o in enumerate(plant.outputs):
                out[f"{o}_nominal"] = nominal[0] if m == 1 else nominal[0][i]
                out[f"{o}_nominal_rate"] = nominal[1] if (m == 1 or r == 0) else nominal[1][i]
        next_nominal = kind.advance(carry.nominal_state, params.nominal, dt, static.substeps)
        return LoopCarry(memory, next_nominal, acc), out

    memory0 = initial_memory(s0, zero_signal, params, ops, law)
    # Batched from the start, or lax.scan traces the cycle twice (see docs/notes/perf.md, _loop.py).
    memory0, acc0 = _batched_like(params, (memory0, _zero_acc(dtype)))
    carry0 = LoopCarry(memory0, nominal_carry0, acc0)
    carry, out = jax.lax.scan(step, carry0, jnp.arange(static.n_cycles))
    summary = finalize(carry.acc)
    if not traces:
        return summary, None
    free = free_motion(s0, params, static)
    for name, values in zip(plant.states, free):
        out[f"{name}_free"] = values
    return summary, {k: out[k] for k in trace_names(plant)}


def free_motion(s0, params: RunParams, static: Static):
    """The exact plant's free motion (u ≡ 0), for the ``<state>_free`` traces.

    **Arguments:**

    - `s0`: the initial state, a tuple of scalars.
    - `params`: the run's :class:`~fpijax._params.RunParams`.
    - `static`: its :class:`~fpijax._params.Static`.

    **Returns:**

    The states at t_n, a tuple of arrays of shape (n_cycles,), one per state.
    """
    m = static.plant.inputs
    dtype = params.simulation.dt.dtype
    zero = jnp.zeros((), dtype) if m == 1 else jnp.zeros((m,), dtype)
    field = static.plant.vector_field

    def step(s, _):
        nxt = rk4(lambda x: field(x, zero, params.plant), s, params.simulation.dt, static.substeps)
        return tuple(nxt), s

    _, states = jax.lax.scan(step, tuple(s0), None, length=static.n_cycles)
    return states


@partial(jax.jit, static_argnames=("static", "traces"))
def closed_loop_jit(params: RunParams, static: Static, traces: bool = False):
    """Jitted :func:`closed_loop` for one parameter set."""
    return closed_loop(params, static, traces)

