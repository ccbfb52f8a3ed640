"""One control cycle, in the order of SPEC §3 (the paper's Figure 1 block diagram):

    measure → errors → kinematic block → rotational deformation → model inverse → plant
    → realized response → metrics
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from . import kinematic, rotation
from .derivatives import output_derivatives
from .force_need import force_need
from .params import RunParams, Static
from .rk4 import rk4
from .plant import vector_field


class ControllerMemory(NamedTuple):
    """What the loop carries from cycle n − 1 into cycle n."""

    state: jnp.ndarray  # (4,) plant state s_n = (q1, q2, v1, v2), m and m/s
    force: jnp.ndarray  # Q_{n−1} (N); Q_{−1} = 0
    integrated_error: jnp.ndarray  # E_n = τ Σ_{i<n} e0_i (m s)
    r_real: jnp.ndarray  # (1,) r_real,n−1 (m/s⁴)
    r_def: jnp.ndarray  # (1,) r_def,n−1 (m/s⁴)


class CycleRecord(NamedTuple):
    """Signals of cycle n (SI units; angles in rad)."""

    error: jnp.ndarray  # e0 = q2N − q2 (m)
    force: jnp.ndarray  # Q_n (N)
    r_des: jnp.ndarray  # m/s⁴
    r_def: jnp.ndarray  # m/s⁴
    r_real: jnp.ndarray  # m/s⁴
    sigma_d: jnp.ndarray  # ∠_D(r_real, r_def)
    sigma_q: jnp.ndarray  # ∠_Dq(Q_n, Q̂(s_n, r_real))
    phi: jnp.ndarray  # θ(r_des,n) − θ(r_real,n−1), 0 when not adapting
    overflow: jnp.ndarray  # bool: an input of the rotation was clipped this cycle


def initial_memory(state) -> ControllerMemory:
    zero = jnp.zeros((), dtype=state.dtype)
    return ControllerMemory(state, zero, zero, jnp.zeros((1,), state.dtype), jnp.zeros((1,), state.dtype))


def control_cycle(
    memory: ControllerMemory, nominal, n, coeffs, params: RunParams, static: Static
) -> tuple[ControllerMemory, CycleRecord]:
    """Advance the closed loop by one control cycle.

    ``nominal`` is (q2N, q2N', q2N'', q2N''', q2N'''') at t_n; ``coeffs`` the kinematic
    block's (c4, c3, c2, c1, c0).
    """
    plant, model, ctrl, dt = params.plant, params.model, params.controller, params.simulation.dt
    s = memory.state

    # 1–2. Measure y0..y3 under the force currently applied, and form the errors.
    measured = output_derivatives(s, memory.force, plant, order=3)
    errors = nominal[:4] - measured

    # 3. Kinematic block.
    r_des = kinematic.desired_response(nominal[4], errors, memory.integrated_error, coeffs)

    # 4. Rotational adaptive deformation.
    adapting = ctrl.adaptive & (n >= ctrl.start)
    r_rot, full_angle, overflow = rotation.deform(
        memory.r_real, r_des[None], memory.r_def, ctrl.lam, ctrl.D
    )
    r_def = jnp.where(adapting, r_rot[0], r_des)
    # For a scalar signal, θ(r_des) − θ(r_real,n−1) is the full angle with the sign of the step.
    phi = jnp.where(adapting, jnp.sign(r_des - memory.r_real[0]) * full_angle, 0.0)
    # Overflow counts the rotation's clipped inputs (SPEC §3 step 4); the metrics below clip
    # their arguments the same way but do not count.
    overflow = adapting & overflow

    # 5. Force from the approximate model.
    force = force_need(s, r_def, model)

    # 6. Plant, under the force held over the cycle.
    s_next = rk4(lambda x: vector_field(x, force, plant), s, dt, static.substeps)

    # 7. Realized response.
    if static.response == "average":
        y3_end = output_derivatives(s_next, force, plant, order=3)[3]
        y3_start = output_derivatives(s, force, plant, order=3)[3]
        r_real = (y3_end - y3_start) / dt
    else:
        r_real = output_derivatives(s, force, plant, order=4)[4]

    # Metrics.
    sigma_d, _ = rotation.angle_metric(r_real[None], r_def[None], ctrl.D)
    force_for_real = force_need(s, r_real, model)
    sigma_q, _ = rotation.angle_metric(force[None], force_for_real[None], ctrl.D_q)

    memory = ControllerMemory(
        state=s_next,
        force=force,
        integrated_error=memory.integrated_error + dt * errors[0],
        r_real=r_real[None],
        r_def=r_def[None],
    )
    record = CycleRecord(
        error=errors[0],
        force=force,
        r_des=r_des,
        r_def=r_def,
        r_real=r_real,
        sigma_d=sigma_d,
        sigma_q=sigma_q,
        phi=phi,
        overflow=overflow,
    )
    return memory, record
