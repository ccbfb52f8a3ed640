"""The doctors of the nominal, the kinematic design and the adaptive law: each declaration is
checked at the run's shapes before the closed loop is traced.

What the loop relies on (docs/method.md), function by function:

- **nominal**: ``init(p)`` gives a carry; ``chain(carry, t, p, r, offset)`` a tuple of r + 1
  float values (y_N … y_N^(r)), each a scalar or of shape (m,), finite at t = 0;
  ``advance(carry, p, τ, substeps)`` a carry of the same structure, shapes and dtypes (the
  scan carries it);
- **kinematic design**: ``desired(top, errors, E, aux, n, τ)`` one float array of the
  signal's shape (a scalar for one input, (m,) otherwise), finite at the first cycle;
- **law**: ``update(state, r_des, p, n, τ)`` the tuple (r_def, phi, overflow), r_def shaped
  like r_des, phi a float scalar, overflow a bool scalar, r_def and phi finite;
  ``observe(state, r_real, r_def, p)`` a state of the structure, shapes and dtypes
  ``init(zero)`` gave, with no NaN; ``sigma_d`` (if offered) a finite float scalar.

Each function is traced with what the loop gives it (the model's floor run at t = 0: its
nominal values and measured outputs), and every ``p.<name>`` it reads must be one of its
``params`` or, for a law or kinematic design, its ``uses``. A failure raises the kind's
error, :class:`~fpijax.NominalError`, :class:`~fpijax.KinematicError` or
:class:`~fpijax.LawError`, naming the declaration, the function, what it returned and what
was expected; an error raised while tracing it is chained (``raise ... from``). The nominal
is traced only (its values at t = 0 come from the plant doctor's probe); the kinematic design
and the law take one small jitted call, compiled fast (its compile time counts, not its
speed).
"""

from __future__ import annotations

from functools import lru_cache, partial
from typing import Any, NamedTuple

import numpy as np

from fpijax._doctor_common import (
    call_user,
    describe_value,
    is_array_of,
    leaves_text,
    same_carry,
    value_text,
)
from fpijax._errors import KinematicError, LawError, NominalError
from fpijax._jnp import jnp

# As the plant doctor's probe: compile time counts, not speed (fpijax/_doctor.py).
_FAST_COMPILE = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}


class NominalKey(NamedTuple):
    """What the nominal probe's program depends on."""

    nominal: Any
    plant: Any
    substeps: int


class ControllerKey(NamedTuple):
    """What the controller probe's program depends on."""

    law: Any
    kinematic: Any
    plant: Any


def _signal_text(m: int) -> str:
    return "shape () (a scalar: the plant has one input)" if m == 1 else f"shape ({m},)"


# ---------------------------------------------------------------------------------------
# The nominal
# ---------------------------------------------------------------------------------------


def check_nominal(params, static) -> None:
    """Check the nominal's ``init``, ``chain`` and ``advance`` at the run's shapes.

    Traced only (``jax.eval_shape``: nothing compiles); the values at t = 0 are checked
    finite by :func:`check_nominal_values`, from the plant doctor's probe.

    **Arguments:**

    - `params`: the run's :class:`~fpijax._params.RunParams` (one point).
    - `static`: its :class:`~fpijax._params.Static`.

    **Returns:**

    Nothing; raises :class:`~fpijax.NominalError` as the module docstring says.
    """
    import jax

    key = NominalKey(static.nominal, static.plant, int(static.substeps))
    jax.eval_shape(partial(_nominal_probe, key=key), params)


def check_nominal_values(static, values) -> None:
    """Refuse a nominal whose y_N^(0..r) at t = 0 (``values``, host) are not finite."""
    if not np.all(np.isfinite(values)):
        raise NominalError(
            f"nominal {static.nominal.name!r}: its chain at t = 0 returns y_N ... "
            f"y_N^({static.plant.order}) = {value_text(values)}; expected finite values: "
            "check its code and the nominal.* values"
        )


def _nominal_probe(params, key: NominalKey):
    """y_N^(0..r) at t = 0 and τ, every function's structure checked as it is traced."""
    kind, plant = key.nominal, key.plant
    label = f"nominal {kind.name!r}"
    call = partial(call_user, NominalError, label, decl=kind, p_types=(kind.param_type,))
    p, dt = params.nominal, params.simulation.dt
    offset = kind.plant_offset(plant, params.plant)
    carry0 = call("init", kind.init, p)
    values0 = _checked_chain(kind, plant, call("chain", kind.chain, carry0,
                                               jnp.zeros((), dt.dtype), p, plant.order, offset))
    carry1 = call("advance", kind.advance, carry0, p, dt, key.substeps)
    problem = same_carry(carry0, carry1)
    if problem:
        raise NominalError(
            f"{label}: its advance returns a carry {leaves_text(carry1)} that cannot follow "
            f"init's {leaves_text(carry0)} from one cycle to the next: {problem}; expected "
            "the same structure, shapes and dtypes"
        )
    values1 = _checked_chain(kind, plant, call("chain", kind.chain, carry1, dt, p, plant.order,
                                               offset))
    return {"values0": values0, "values1": values1}


def _checked_chain(kind, plant, values):
    """The chain stacked (r + 1, m), or a NominalError about what ``chain`` returned."""
    r, m = plant.order, plant.inputs
    label = f"nominal {kind.name!r}"
    want = (f"a tuple of r + 1 = {r + 1} float values (y_N, y_N', ..., y_N^({r})), each of "
            + ("shape ()" if m == 1 else f"shape () or ({m},)"))
    if not isinstance(values, (tuple, list)) or len(values) != r + 1:
        raise NominalError(f"{label}: its chain returns {describe_value(values)} for a plant "
                           f"of relative order {r}; expected {want}")
    shapes = [()] if m == 1 else [(), (m,)]
    for j, v in enumerate(values):
        if not any(is_array_of(v, s) for s in shapes):
            raise NominalError(f"{label}: its chain gives y_N^({j}) as {describe_value(v)}; "
                               f"expected {want}")
    return jnp.stack([jnp.broadcast_to(jnp.asarray(v), (m,)) for v in values])


# ---------------------------------------------------------------------------------------
# The kinematic design and the law
# ---------------------------------------------------------------------------------------


def check_controller(params, static, nominal0, measured) -> None:
    """Check the kinematic design and the law at the first cycle of the model's floor run.

    **Arguments:**

    - `params`: the run's :class:`~fpijax._params.RunParams` (one point).
    - `static`: its :class:`~fpijax._params.Static`.
    - `nominal0`: y_N^(0..r) at t = 0, shape (r + 1,) or (r + 1, m) (host).
    - `measured`: y^(0..r−1) at the floor run's initial state, shape (r,) or (r, m).

    **Returns:**

    Nothing; raises :class:`~fpijax.KinematicError` or :class:`~fpijax.LawError` as the
    module docstring says.
    """
    plant, law, kin = static.plant, static.law, static.kinematic
    r = plant.order
    nominal0, measured = np.asarray(nominal0, float), np.asarray(measured, float)
    top, errors = nominal0[r], nominal0[:r] - measured
    out = _controller_jit()(params, ControllerKey(law, kin, plant), top, errors)
    out = {k: _host(v) for k, v in out.items()}
    inputs_finite = bool(np.all(np.isfinite(top)) and np.all(np.isfinite(errors)))
    if inputs_finite and not np.all(np.isfinite(out["r_des"])):
        raise KinematicError(
            f"kinematic design {kin.name!r}: its desired returns r_des = "
            f"{value_text(out['r_des'])} at the first cycle (y_N^({r}) = {value_text(top)}, "
            f"errors = {value_text(errors)}, E = 0); expected a finite value: check its code "
            "and the controller.* values (a division by zero?)"
        )
    if not np.all(np.isfinite(out["r_des"])):
        return  # nothing finite to give the law: the plant doctor says why
    label = f"law {law.name!r}"
    for what, name in (("r_def", "update's r_def"), ("phi", "update's phi"),
                       ("sigma_d", "sigma_d")):
        if what in out and not np.all(np.isfinite(out[what])):
            raise LawError(
                f"{label}: its {name} is {value_text(out[what])} at the first cycle (r_des = "
                f"{value_text(out['r_des'])}); expected a finite value: check its code and "
                "the controller.* values"
            )
    for what, name in (("state0", "init"), ("state1", "observe")):
        if any(np.isnan(np.asarray(x)).any() for x in _float_leaves(out[what])):
            raise LawError(
                f"{label}: its {name} returns a state holding NaN ({_tree_values(out[what])});"
                " expected a state without NaN (a NaN would carry into every later cycle)"
            )


def _controller_probe(params, key: ControllerKey, top, errors):
    """The first cycle's kinematic block and law, every function's structure checked at
    trace time (the floor run's y_N^(r) and errors; r_real = r_def for ``observe``)."""
    law, kin, plant = key.law, key.kinematic, key.plant
    from fpijax._law import bind

    r, m = plant.order, plant.inputs
    ctrl, dt = params.controller, params.simulation.dt
    zero = jnp.zeros((), dt.dtype) if m == 1 else jnp.zeros((m,), dt.dtype)
    top, errors = top.astype(dt.dtype), errors.astype(dt.dtype)  # the loop's dtype
    n = jnp.zeros((), jnp.arange(1).dtype)  # what the loop's scan gives: its cycle index
    shape = () if m == 1 else (m,)

    kcall = partial(call_user, KinematicError, f"kinematic design {kin.name!r}", decl=kin,
                    p_types=(kin.param_type,))
    aux = kcall("prepare", kin.prepare, bind(kin, ctrl.kinematic, ctrl), r)
    r_des = kcall("desired", kin.desired, top, tuple(errors[j] for j in range(r)), zero, aux,
                  n, dt)
    if not is_array_of(r_des, shape):
        raise KinematicError(
            f"kinematic design {kin.name!r}: its desired returns {describe_value(r_des)}; "
            f"expected r_des, one float array of {_signal_text(m)}, in the unit of y^({r})"
        )

    label = f"law {law.name!r}"
    lcall = partial(call_user, LawError, label, decl=law, p_types=(law.param_type,))
    p = bind(law, ctrl.law, ctrl)
    state0 = lcall("init", law.init, zero)
    out = lcall("update", law.update, state0, r_des, p, n, dt)
    want = (f"the tuple (r_def, phi, overflow): r_def shaped like r_des ({_signal_text(m)}), "
            "phi a float scalar (rad; 0 for a law without one), overflow a bool scalar")
    if not isinstance(out, (tuple, list)) or len(out) != 3:
        raise LawError(f"{label}: its update returns {describe_value(out)}; expected {want}")
    r_def, phi, overflow = out
    for name, value, ok in (("r_def", r_def, is_array_of(r_def, shape)),
                            ("phi", phi, is_array_of(phi, ())),
                            ("overflow", overflow, is_array_of(overflow, (), "bool"))):
        if not ok:
            raise LawError(f"{label}: its update gives {name} as {describe_value(value)}; "
                           f"expected {want}")
    state1 = lcall("observe", law.observe, state0, r_def, r_def, p)
    problem = same_carry(state0, state1)
    if problem:
        raise LawError(
            f"{label}: its observe returns a state {leaves_text(state1)} that cannot follow "
            f"init's {leaves_text(state0)} from one cycle to the next (the loop's scan "
            f"carries it): {problem}; expected the same structure, shapes and dtypes"
        )
    found = {"r_des": r_des, "r_def": r_def, "phi": phi, "state0": state0, "state1": state1}
    if law.sigma_d is not None:
        sigma = lcall("sigma_d", law.sigma_d, state1, r_def, r_def, p)
        if not is_array_of(sigma, ()):
            raise LawError(f"{label}: its sigma_d returns {describe_value(sigma)}; expected "
                           "one float scalar (rad)")
        found["sigma_d"] = sigma
    return found


@lru_cache(maxsize=1)
def _controller_jit():
    import jax

    return jax.jit(_controller_probe, static_argnames="key", compiler_options=_FAST_COMPILE)


def _host(tree):
    import jax

    return jax.tree.map(np.asarray, tree)


def _float_leaves(tree) -> list:
    import jax

    return [x for x in jax.tree.leaves(tree) if np.asarray(x).dtype.kind == "f"]


def _tree_values(tree) -> str:
    import jax

    return ", ".join(value_text(x) for x in jax.tree.leaves(tree)) or "()"

