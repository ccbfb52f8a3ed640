"""One control cycle, in the order of docs/method.md (the paper's Figure 1 block diagram):

    measure → errors → kinematic block → adaptive law → model inverse → plant
    → realized response → metrics

The cycle knows no plant, no kinematic design and no law by name: it calls the plant's
:class:`~fpijax._lie.Derivations`, a :class:`~fpijax.Kinematic` and a :class:`~fpijax.Law`
(and the law's σ_d where it offers one). Two reuses change no number:
- y0..y^(r−1) at s_{n+1} under Q_n, computed for the realized response, *are* the next
  cycle's measurement, so they are carried instead of recomputed;
- where y^(r−1) is affine in the held input with a constant slope (two_mass's closed form:
  b1/(m1·m2)), y^(r−1)(s_n, Q_n) = y^(r−1)(s_n, Q_{n−1}) + slope·(Q_n − Q_{n−1}).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from fpijax._fastmath import component_sum, matvec
from fpijax._metrics import significance
from fpijax._once import computed_together
from fpijax._rk4 import rk4


class ControllerMemory(NamedTuple):
    """What the loop carries from cycle n − 1 into cycle n."""

    state: tuple  # s_n
    force: jnp.ndarray  # Q_{n−1}; Q_{−1} = 0
    measured: tuple  # (y, …, y^(r−1)) at s_n under Q_{n−1}
    integrated_error: jnp.ndarray  # E_n = τ Σ_{i<n} e0_i
    law: Any  # the adaptive law's state


class CycleRecord(NamedTuple):
    """Signals of cycle n (scalars for m = 1, shape (m,) otherwise; angles in rad)."""

    error: jnp.ndarray  # e0 = y_N − y
    force: jnp.ndarray  # Q_n
    r_des: jnp.ndarray
    r_def: jnp.ndarray
    r_real: jnp.ndarray
    sigma_d: jnp.ndarray  # ∠_D(r_real, r_def)
    sigma_q: jnp.ndarray  # ∠_Dq(Q_n, Q̂(s_n, r_real))
    phi: jnp.ndarray  # the law's adaptation angle, 0 when not adapting
    overflow: jnp.ndarray  # bool: an input of the law was clipped this cycle
    overflow_q: jnp.ndarray  # bool: Q or Q̂(r_real) reached D_q and was clipped in σ_q


def _size(x):
    """|x| of a scalar, the Euclidean norm of an m-vector (what the augmentation clips)."""
    return jnp.abs(x) if jnp.ndim(x) == 0 else jnp.sqrt(component_sum(x * x))


def apply_need(need, r):
    """The force Q̂ = a + b·r from a force need (a matrix product for m > 1).

    **Arguments:**

    - `need`: (a, b) from ``Derivations.force_need``.
    - `r`: the response asked for (unit of y^(r)), a scalar or shape (m,).

    **Returns:**

    Q̂ (input unit), shaped like ``a``.
    """
    a, b = need
    # Term by term for m > 1: a batched dot would be a kernel of its own (fpijax/_fastmath.py).
    return a + (b * r if jnp.ndim(b) == 0 else matvec(b, r))


class Controller(NamedTuple):
    """The controller's declarations and their bound parameters ``p``, for one run."""

    kinematic: Any  # the Kinematic
    aux: Any  # kinematic.prepare(p, r): what it computes once per run
    law: Any  # the Law
    p: Any  # the law's p (law.param_type)


def initial_memory(state, zero_signal, params, ops, law) -> ControllerMemory:
    """The memory cycle 0 starts from: s_0, Q_{−1} = 0, its measurement, E_0 = 0 and the
    law's initial state."""
    return ControllerMemory(
        state=state,
        force=zero_signal,
        measured=ops.output_chain(state, zero_signal, params.plant),
        integrated_error=zero_signal,
        law=law.init(zero_signal),
    )


def control_cycle(memory: ControllerMemory, nominal, n, controller: Controller, params, static,
                  ops):
    """Advance the closed loop by one control cycle (the module docstring's steps).

    **Arguments:**

    - `memory`: the :class:`ControllerMemory` carried into cycle n.
    - `nominal`: (y_N, …, y_N^(r)) at t_n.
    - `n`: the cycle index (an int array).
    - `controller`: the run's :class:`Controller`.
    - `params`: the run's :class:`~fpijax._params.RunParams`.
    - `static`: its :class:`~fpijax._params.Static`.
    - `ops`: the plant's :class:`~fpijax._lie.Derivations` (the model's force need where a
        model form differs).

    **Returns:**

    (memory for cycle n + 1, :class:`CycleRecord` of cycle n).
    """
    law, p = controller.law, controller.p
    plant, ctrl, dt = params.plant, params.controller, params.simulation.dt
    r = static.plant.order
    s = memory.state

    # 1–2. Measure y..y^(r−1) under the force currently applied (carried); the errors.
    errors = tuple(n_j - y_j for n_j, y_j in zip(nominal[:r], memory.measured))

    # 3. Kinematic block.
    r_des = controller.kinematic.desired(
        nominal[r], errors, memory.integrated_error, controller.aux, n, dt
    )

    # 4. Adaptive deformation.
    adapting = ctrl.adaptive & (n >= ctrl.start)
    proposal, phi, overflow = law.update(memory.law, r_des, p, n, dt)
    r_def = jnp.where(adapting, proposal, r_des)
    phi = jnp.where(adapting, phi, 0.0)
    overflow = adapting & overflow

    # 5. Force from the approximate model.
    need = ops.force_need(s, params.model)
    force = apply_need(need, r_def)

    # 6. Plant, under the force held over the cycle.
    vector_field = static.plant.vector_field
    if static.plant.inputs > 1:
        # One kernel per RK4 stage for the joint accelerations, not one per joint
        # (fpijax/_once.py; see docs/notes/perf.md, _cycle.py).
        def field(x):
            return computed_together(tuple(vector_field(x, force, plant)), inputs=tuple(x))
    else:
        def field(x):
            return vector_field(x, force, plant)
    s_next = rk4(field, s, dt, static.substeps)

    # 7. Realized response.
    measured_next = ops.output_chain(s_next, force, plant)
    if static.response == "average":
        if ops.chain_slope is not None:
            top_start = memory.measured[r - 1] + ops.chain_slope(plant) * (force - memory.force)
        else:
            top_start = ops.output_chain(s, force, plant)[r - 1]
        r_real = (measured_next[r - 1] - top_start) / dt
    else:
        r_real = ops.output_top(s, force, plant)

    # Metrics: they do not depend on the law. A law may offer σ_d from what its state already
    # holds (the rotation's angle coordinates): the same number, computed once.
    law_state = law.observe(memory.law, r_real, r_def, p)
    if law.sigma_d is not None:
        sigma_d = law.sigma_d(law_state, r_real, r_def, p)
    else:
        sigma_d = significance(r_real, r_def, ctrl.D)
    force_real = apply_need(need, r_real)
    sigma_q = significance(force, force_real, ctrl.D_q)
    # σ_q is exactly 0 where both forces clip at D_q: count such cycles, as for the rotation.
    overflow_q = (_size(force) >= ctrl.D_q) | (_size(force_real) >= ctrl.D_q)

    memory = ControllerMemory(
        state=tuple(s_next),
        force=force,
        measured=tuple(measured_next),
        integrated_error=memory.integrated_error + dt * errors[0],
        law=law_state,
    )
    record = CycleRecord(
        errors[0], force, r_des, r_def, r_real, sigma_d, sigma_q, phi, overflow, overflow_q
    )
    return memory, record
