"""One control cycle, in the order of SPEC §3 (the paper's Figure 1 block diagram):

    measure → errors → kinematic block → rotational deformation → model inverse → plant
    → realized response → metrics

The hot path uses the hand-derived chains of :mod:`fpijax.plants.two_mass_closed` and the scalar
(angle-coordinate) form of the rotation, both held equal to their autodiff and general
counterparts by the tests. Two reuses change no number:
- y0..y3 at s_{n+1} under Q_n, computed for the realized response, *are* the next cycle's
  measurement, so they are carried instead of recomputed;
- y3 is affine in the held force, so y3(s_n, Q_n) = y3(s_n, Q_{n−1}) + b1·(Q_n − Q_{n−1})/(m1·m2).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from fpijax.plants import two_mass_closed as closed_form
from fpijax import _kinematic as kinematic
from fpijax._params import RunParams, Static
from fpijax.plants.two_mass import PlantState, vector_field
from fpijax._rk4 import rk4
from fpijax._rotation import angle_coordinate, deform_scalar


class ControllerMemory(NamedTuple):
    """What the loop carries from cycle n − 1 into cycle n."""

    state: PlantState  # s_n = (q1, q2, v1, v2), m and m/s
    force: jnp.ndarray  # Q_{n−1} (N); Q_{−1} = 0
    measured: tuple  # (y0, y1, y2, y3) at s_n under Q_{n−1}
    integrated_error: jnp.ndarray  # E_n = τ Σ_{i<n} e0_i (m s)
    theta_real: jnp.ndarray  # θ(r_real,n−1) (rad); r_real,−1 = 0
    theta_def: jnp.ndarray  # θ(r_def,n−1) (rad); r_def,−1 = 0
    clipped: jnp.ndarray  # bool: r_real,n−1 or r_def,n−1 was clipped in its augmentation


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


def initial_memory(state: PlantState, params: RunParams) -> ControllerMemory:
    zero = jnp.zeros((), dtype=state.q1.dtype)
    return ControllerMemory(
        state=state,
        force=zero,
        measured=closed_form.output_chain(state, zero, params.plant),
        integrated_error=zero,
        theta_real=zero,
        theta_def=zero,
        clipped=jnp.zeros((), bool),
    )


def control_cycle(
    memory: ControllerMemory, nominal, n, coeffs, params: RunParams, static: Static
) -> tuple[ControllerMemory, CycleRecord]:
    """Advance the closed loop by one control cycle.

    ``nominal`` is (q2N, q2N', q2N'', q2N''', q2N'''') at t_n; ``coeffs`` the kinematic
    block's (c4, c3, c2, c1, c0).
    """
    plant, model, ctrl, dt = params.plant, params.model, params.controller, params.simulation.dt
    s = memory.state

    # 1–2. Measure y0..y3 under the force currently applied (carried), and form the errors.
    errors = tuple(n_j - y_j for n_j, y_j in zip(nominal[:4], memory.measured))

    # 3. Kinematic block.
    r_des = kinematic.desired_response(nominal[4], errors, memory.integrated_error, coeffs)

    # 4. Rotational adaptive deformation (scalar form of rotation.deform).
    adapting = ctrl.adaptive & (n >= ctrl.start)
    theta_des, des_clipped = angle_coordinate(r_des, ctrl.D)
    r_def = jnp.where(
        adapting,
        deform_scalar(memory.theta_real, theta_des, memory.theta_def, ctrl.lam, ctrl.D),
        r_des,
    )
    phi = jnp.where(adapting, theta_des - memory.theta_real, 0.0)
    overflow = adapting & (des_clipped | memory.clipped)

    # 5. Force from the approximate model: Q̂(s, r) = A + B·r.
    need_a, need_b = closed_form.force_need_affine(s, model)
    force = need_a + need_b * r_def

    # 6. Plant, under the force held over the cycle.
    s_next = rk4(lambda x: vector_field(x, force, plant), s, dt, static.substeps)

    # 7. Realized response.
    measured_next = closed_form.output_chain(s_next, force, plant)
    if static.response == "average":
        y3_start = memory.measured[3] + plant.b1 * (force - memory.force) / (plant.m1 * plant.m2)
        r_real = (measured_next[3] - y3_start) / dt
    else:
        r_real = closed_form.output_fourth(s, force, plant)

    # Metrics: for scalars ∠_D(a, b) = |θ(a) − θ(b)| (see rotation.py).
    theta_real, real_clipped = angle_coordinate(r_real, ctrl.D)
    theta_def, def_clipped = angle_coordinate(r_def, ctrl.D)
    sigma_d = jnp.abs(theta_real - theta_def)
    theta_q, _ = angle_coordinate(force, ctrl.D_q)
    theta_q_real, _ = angle_coordinate(need_a + need_b * r_real, ctrl.D_q)
    sigma_q = jnp.abs(theta_q - theta_q_real)

    memory = ControllerMemory(
        state=s_next,
        force=force,
        measured=measured_next,
        integrated_error=memory.integrated_error + dt * errors[0],
        theta_real=theta_real,
        theta_def=theta_def,
        clipped=real_clipped | def_clipped,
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
