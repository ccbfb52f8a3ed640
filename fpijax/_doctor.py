"""The plant doctor: checks a declaration at its initial state before anything is simulated.

What the controller relies on (docs/method.md) is checked for the **model** (the plant type at the
model's parameters, from the model's own initial state, the one its floor run starts from):

- the vector field returns one float derivative per declared state, as a tuple of scalars;
- the output has one component per input (a scalar for m = 1, shape (m,) otherwise);
- the declared relative order r is the true one: ∂y^(j)/∂u = 0 for j < r and the gain
  B = ∂y^(r)/∂u is non-singular (its condition number is reported);
- the initial state is finite.

The **exact plant** (the config's ``plant.*``) is checked where it starts: its initial state
and the first cycle's force need Q̂(s_0, r_des,0) must be finite, or it cannot start. Its true
relative order may differ from the model's (two_mass with b1 > 0 has order 3, docs/method.md): that
is an :class:`OrderWarning`, never a refusal.

A nominal that offers the C^r check (one made by :meth:`fpijax.Nominal.from_function`, whose
derivatives are autodiff of user code) is checked first, over [0, t_end]: a derivative up to
order r that jumps (a kink of a piecewise profile) raises :class:`NominalError`, naming the
order and the time (fpijax/_nominal.py says why it refuses rather than warns).

Before the plant is probed, the nominal's functions are checked at the run's shapes, and after
the model passes, the kinematic design's and the law's at the floor run's first cycle
(fpijax/_doctor_laws.py: :class:`NominalError`, :class:`KinematicError`, :class:`LawError`).

"Zero" is relative: ∂y^(j)/∂u is scaled to ∂y^(j)/∂u / Λ^j (Λ the mean kinematic pole, the
closed loop's rate), so that gains of different orders compare in one unit, and a gain below
:data:`ORDER_RTOL` times the largest scaled gain of its output counts as absent. The
derivations are the ones the cycle uses (the plant's closed forms where it has them), in one
small jitted call; a failure raises :class:`PlantError` (a ConfigError: the CLI prints it
and exits 2) naming the plant, what is wrong and what to check.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np

from fpijax._errors import NominalError, OrderWarning, PlantError
from fpijax._jnp import jnp

# Absent input: a scaled gain below this fraction of the output's largest. Autodiff gives
# exact zeros where the input is structurally absent; 1e-9 leaves 7 digits for rounding.
ORDER_RTOL = 1e-9
# A gain matrix worse conditioned than this leaves under 4 significant digits in B⁻¹.
COND_MAX = 1e12


# ---------------------------------------------------------------------------------------
# What the doctor found
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Examination:
    """One plant at one parameter set, at its initial state.

    ``state``: the initial state (name → value, in the state units); ``gains``: ∂y^(j)/∂u
    for j = 0..r (scalars, or (m, m) arrays for m > 1) at that state under u = 0, in units
    of y/(u t^j);
    ``orders``: the true relative order of each output (None where the input reaches it in
    none of them); ``condition``: the condition number of B = ∂y^(r)/∂u (1 for m = 1).
    """

    state: dict[str, float]
    gains: tuple
    orders: tuple
    condition: float

    @property
    def finite(self) -> bool:
        """Whether every component of the initial state is finite."""
        return all(math.isfinite(v) for v in self.state.values())


@dataclass(frozen=True)
class Diagnosis:
    """What :func:`diagnose` found.

    - ``plant``: the Plant declaration checked.
    - ``model``, ``exact``: the :class:`Examination` of the model (at the model's
      parameters, from its own initial state) and of the exact plant (where it starts).
    - ``force``: the first cycle's force Q_0 at the exact plant's start (input unit; shape
      (m,) for m > 1).
    - ``exact_can_start``: whether the exact plant's initial state and Q_0 are finite.
    """

    plant: Any  # the Plant declaration
    model: Examination
    exact: Examination
    force: Any
    exact_can_start: bool

    def lines(self) -> list[str]:
        """One line per check, for ``fpijax check``."""
        plant, r, m = self.plant, self.plant.order, self.plant.inputs
        fmt = _fmt_array
        states = ", ".join(plant.states)
        outputs = ", ".join(plant.outputs)
        exact_order = _order_text(self.exact.orders)
        if self.exact.finite and exact_order != str(r):
            exact_note = f"; the exact plant's: {exact_order} (warned)"
        else:
            exact_note = ""
        below = _dname(plant, 0) if r == 1 else f"{_dname(plant, 0)} ... {_dname(plant, r - 1)}"
        zeros = f"{below} free of u"
        unit = _gain_unit(plant, r)
        lines = [
            f"doctor: plant '{plant.name}' at the model's parameters, from its initial state:",
            f"  states: {len(plant.states)} ({states}), one float derivative each",
            f"  outputs: {m} ({outputs}), one per input",
            f"  relative order: {r} as declared ({zeros}); gain B = d{_dname(plant, r)}/du = "
            f"{fmt(self.model.gains[r])}{' ' + unit if unit else ''}{exact_note}",
            f"  condition number of B: {self.model.condition:.3g}"
            + (" (one input)" if m == 1 else ""),
            f"  initial state finite: model ({_state_text(self.model.state)}); exact plant "
            + (
                f"({_state_text(self.exact.state)})"
                if self.exact.finite
                else f"NOT finite ({_state_text(self.exact.state)})"
            ),
        ]
        u = plant.unit("u")
        if self.exact_can_start:
            lines.append(
                f"  first force need finite: Q_0 = {fmt(self.force)}"
                f"{' ' + u if u else ''} at the exact plant's initial state"
            )
        else:
            lines.append(
                f"  first force need: Q_0 = {fmt(self.force)}: the exact plant cannot "
                "start at the config's point (fpijax run refuses it; sweep points "
                "that cannot start are marked start_failed)"
            )
        return lines


# ---------------------------------------------------------------------------------------
# The checks
# ---------------------------------------------------------------------------------------


def diagnose(config, *, exact: str = "raise") -> Diagnosis:
    """Check a configuration's plant declaration at its initial state, before a run.

    What is checked is in the module docstring (and docs/method.md, "The plant doctor"):
    the model's structure, relative order, gain and initial state; the exact plant's start;
    a function nominal's C^r check. One small jitted call, float64 switched on.

    **Arguments:**

    - `config`: a validated :class:`~fpijax.Config` (from :func:`fpijax.load_config`).
    - `exact`: ``"raise"`` (default) refuses an exact plant that cannot start, as a single
        run does; ``"report"`` only records it in ``Diagnosis.exact_can_start``, as a sweep
        does (its points are then marked ``start_failed`` one by one).

    **Returns:**

    A :class:`Diagnosis`: the model's and the exact plant's :class:`Examination` (initial
    state, gains ∂y^(j)/∂u, true orders, condition number of B) and the first cycle's force
    Q_0 (input unit); ``Diagnosis.lines()`` is what ``fpijax check`` prints.

    **Raises:**

    - :class:`~fpijax.PlantError` for anything the model fails, and where the exact plant
        cannot start with ``exact="raise"``; the message names the plant, what is wrong and
        what to check.
    - :class:`~fpijax.NominalError` for a nominal made from a function that is not C^r.
    - `ValueError` for an `exact` other than ``"raise"`` and ``"report"``.

    Warns :class:`~fpijax.OrderWarning` where the exact plant's true relative order differs
    from the declared one (a model-form error, never a refusal).
    """
    from fpijax._params import from_config
    from fpijax._precision import enable_x64

    enable_x64()  # before the arrays are made: float64, as a run's
    params, static = from_config(config)
    return diagnose_params(params, static, exact=exact)


def diagnose_params(params, static, *, exact: str = "raise") -> Diagnosis:
    """:func:`diagnose` for one point given as its parameter pytrees.

    **Arguments:**

    - `params`: the point's :class:`~fpijax._params.RunParams` (unbatched).
    - `static`: its :class:`~fpijax._params.Static`.
    - `exact`: as for :func:`diagnose`.

    **Returns:**

    A :class:`Diagnosis`, raising and warning as :func:`diagnose` does.
    """
    from fpijax._precision import enable_x64

    if exact not in ("raise", "report"):
        raise ValueError(f"exact: got {exact!r}; allowed: 'raise', 'report'")
    enable_x64()
    if getattr(static, "model", None) is not None:  # a model form: each declaration checked
        from fpijax._form import floor_params  # as its own model, the model at its own start

        diagnose_params(*floor_params(params, static), exact="raise")
        params, static = params._replace(model=params.plant), static._replace(model=None)
    plant = static.plant
    from fpijax._doctor_laws import check_controller, check_nominal, check_nominal_values

    check_nominal(params, static)  # its structure first: the C^r check and the probe trace it
    _check_nominal(params, static)
    probe = _probe_jit()
    floor = params._replace(plant=params.model)  # the model's own run (the exact-model floor)
    key = probe_key(static)
    at_model = {k: np.asarray(v) for k, v in probe(floor, key).items()}
    raw = {k: np.asarray(v) for k, v in probe(params, key).items()}
    check_nominal_values(static, at_model["nominal"])  # before the plant is blamed for it
    rate = float(np.mean(np.asarray(params.controller.lambdas)))
    model = _examine(plant, at_model["state"], at_model["gains"], rate)
    exact_ex = _examine(plant, raw["state"], raw["gains"], rate)
    name = plant.name

    # The model: what the controller relies on.
    if not model.finite:
        raise PlantError(
            f"plant {name!r}: the model's initial state is not finite at the model's "
            f"parameters ({_state_text(model.state)}); check the plant's initial_state and "
            "the model.* values (a steady state that does not exist?), or initial.*"
        )
    _check_order(plant, model, params, static, rate)
    # The kinematic design and the law at the floor run's first cycle (finite: checked above).
    check_controller(params, static, at_model["nominal"], at_model["values"])

    # The exact plant: where it starts, and its own order.
    force = first_force(raw, params.controller.lambdas, plant.inputs)
    can_start = exact_ex.finite and bool(np.all(np.isfinite(force)))
    if not can_start and exact == "raise":
        if not exact_ex.finite:
            raise PlantError(
                f"plant {name!r}: the exact plant cannot start: its initial state is not "
                f"finite ({_state_text(exact_ex.state)}) at the config's plant.* values; "
                "check the plant's initial_state and the plant.* values (a steady state "
                "that does not exist?), or initial.*"
            )
        raise PlantError(
            f"plant {name!r}: the first cycle's force need is not finite (Q_0 = "
            f"{_fmt_array(force)}) at the exact plant's initial state; check the model.* "
            "values and the plant's initial_state (the model's force-need gain B^-1 there "
            f"is {_fmt_array(raw['need_gain'])})"
        )
    measured = exact_ex.finite and all(np.all(np.isfinite(g)) for g in exact_ex.gains)
    if measured and tuple(exact_ex.orders) != (plant.order,) * plant.inputs:
        warnings.warn(
            f"plant {name!r}: the exact plant's relative order is "
            f"{_order_text(exact_ex.orders)} at its initial state, the declared (model's) is "
            f"{plant.order}: {_order_detail(plant, exact_ex)}; the controller runs with the "
            "model's order (a model-form error, as two_mass's friction b1 > 0)",
            OrderWarning,
            stacklevel=3,
        )
    return Diagnosis(plant, model, exact_ex, force, can_start)


def _check_nominal(params, static) -> None:
    """Refuse a nominal that offers the C^r check (one made from a function) and fails it
    over [0, t_end]: its autodiff feed-forward would be wrong at the kink (fpijax._nominal)."""
    kind, plant = static.nominal, static.plant
    if not kind.smooth_check:
        return
    from fpijax._nominal import smoothness_problem

    t_end = static.n_cycles * float(params.simulation.dt)
    offset = kind.plant_offset(plant, params.plant)
    problem = smoothness_problem(kind, params.nominal, plant.order, t_end, plant.unit("t"),
                                 plant.unit("y"), offset)
    if problem:
        raise NominalError(problem)


def _check_order(plant, model: Examination, params, static, rate: float) -> None:
    """Refuse a model whose declared order is not its true one, or whose B is singular."""
    name, r, m = plant.name, plant.order, plant.inputs
    gains = model.gains
    bad = [j for j, g in enumerate(gains) if not np.all(np.isfinite(g))]
    if bad:
        j = bad[0]
        raise PlantError(
            f"plant {name!r}: d{_dname(plant, j)}/du is not finite ({_fmt_array(gains[j])}) "
            f"at the model's initial state ({_state_text(model.state)}); check the vector "
            "field and output there (a division by zero, a square root of a negative?)"
        )
    orders = model.orders
    if any(o is None for o in orders) and len(plant.states) > r:
        # Failure path only: look further up the chain (autodiff) to tell "declared too low"
        # from "the input never reaches the output".
        more = np.asarray(_extended_jit()(params, probe_key(static)))
        model = _examine(plant, model.state, tuple(np.asarray(g) for g in more), rate)
        gains, orders = model.gains, model.orders
    if tuple(orders) == (r,) * m:
        if m > 1 and not (model.condition < COND_MAX):
            raise PlantError(
                f"plant {name!r}: the gain matrix B = d{_dname(plant, r)}/du is singular at "
                f"the model's initial state (condition number {model.condition:.3g}, B = "
                f"{_fmt_array(gains[r])}): the force need B^-1 (r - A) does not exist; "
                "check that each input reaches the outputs independently, and the model.* "
                "values"
            )
        return
    if all(o is None for o in orders):
        raise PlantError(
            f"plant {name!r}: the input does not reach the output: d{_dname(plant, 0)}/du ... "
            f"d{_dname(plant, len(gains) - 1)}/du are all 0 at the model's initial state, so "
            "the input gain is zero and the model's force need does not exist; check that "
            "the vector field uses u, and the model.* values that multiply it"
        )
    raise PlantError(
        f"plant {name!r} declares relative order {r}, but at the model's initial state "
        f"{_order_detail(plant, model)}; check the plant's order (the first derivative of "
        "the output that the input enters) against its vector field"
    )


def _examine(plant, state, gains, rate: float) -> Examination:
    m = plant.inputs
    gains = tuple(np.asarray(g) for g in gains)
    scaled = np.stack(
        [np.abs(g).reshape(m, -1).max(axis=1) / rate**j for j, g in enumerate(gains)]
    )  # (orders, m): per output row
    orders = []
    for i in range(m):
        col = scaled[:, i]
        top = np.max(col) if np.all(np.isfinite(col)) else np.inf
        present = np.nonzero(col > ORDER_RTOL * top)[0] if top > 0 else []
        orders.append(int(present[0]) if len(present) else None)
    r = plant.order
    if m == 1:
        condition = 1.0
    else:
        B = gains[r] if r < len(gains) else np.full((m, m), np.nan)
        condition = float(np.linalg.cond(B)) if np.all(np.isfinite(B)) else math.inf
    if not isinstance(state, dict):
        state = dict(zip(plant.states, (float(v) for v in np.asarray(state).reshape(-1))))
    return Examination(state, gains, tuple(orders), condition)


# ---------------------------------------------------------------------------------------
# The traced part: one call per command at one point
# ---------------------------------------------------------------------------------------


class ProbeKey(NamedTuple):
    """What the probe's program depends on (a :class:`~fpijax._params.Static` has more:
    the cycle count, the law…, which would recompile it for nothing)."""

    plant: Any
    nominal: Any  # the Nominal declaration
    closed_form: bool


def probe_key(static) -> ProbeKey:
    """The part of a :class:`~fpijax._params.Static` the probe's program depends on."""
    return ProbeKey(static.plant, static.nominal, static.closed_form)


# One probe a command: its compile time counts, not its speed (see docs/notes/perf.md, _doctor.py).
_FAST_COMPILE = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}


@lru_cache(maxsize=1)
def _probe_jit():
    import jax

    return jax.jit(_probe, static_argnames="key", compiler_options=_FAST_COMPILE)


@lru_cache(maxsize=1)
def _probe_batched_jit():
    import jax

    def batched(params, key, axes):
        return jax.vmap(lambda p: _probe(p, key), in_axes=(axes,))(params)

    return jax.jit(batched, static_argnames=("key", "axes"), compiler_options=_FAST_COMPILE)


@lru_cache(maxsize=1)
def _extended_jit():
    import jax

    return jax.jit(_extended_gains, static_argnames="key", compiler_options=_FAST_COMPILE)


def _zero_input(plant, dtype):
    return jnp.zeros((), dtype) if plant.inputs == 1 else jnp.zeros((plant.inputs,), dtype)


def _nominal0(params, static):
    """(y_N, …, y_N^(r)) at t = 0, as the loop computes them (docs/method.md)."""
    plant, kind = static.plant, static.nominal
    offset = kind.plant_offset(plant, params.plant)
    t0 = jnp.zeros((), params.simulation.dt.dtype)
    values = kind.chain(kind.init(params.nominal), t0, params.nominal, plant.order, offset)
    if plant.inputs > 1:
        values = tuple(jnp.broadcast_to(v, (plant.inputs,)) for v in values)
    return values


def _call(plant, what: str, fn, *args):
    """``fn(*args)``, a user function of ``plant``; what it raises becomes a PlantError."""
    try:
        return fn(*args)
    except PlantError:
        raise
    except Exception as exc:  # a user's function: any error is the declaration's
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise PlantError(
            f"plant {plant.name!r}: its {what} raised {type(exc).__name__}"
            + (f": {text[:300]}" if text else "")
            + f"; it was called with a state of {len(plant.states)} scalars "
            f"({', '.join(plant.states)}), "
            + ("a scalar input" if plant.inputs == 1 else f"an input of shape ({plant.inputs},)")
            + " and the parameters as p.<name>; check its code against the declaration"
        ) from None


def _describe_value(x) -> str:
    if isinstance(x, (tuple, list, dict)):
        return f"a {type(x).__name__} of {len(x)}"
    try:
        return f"shape {tuple(jnp.shape(x))} and dtype {jnp.result_type(x)}"
    except TypeError:
        return f"a {type(x).__name__}"


def _is_float_scalar(x, shape=()) -> bool:
    try:
        return tuple(jnp.shape(x)) == shape and bool(
            jnp.issubdtype(jnp.result_type(x), jnp.floating)
        )
    except TypeError:
        return False


def _scalar(plant, what: str, x):
    if not _is_float_scalar(x):
        raise PlantError(
            f"plant {plant.name!r}: its {what} returns {_describe_value(x)}; expected a real "
            "float scalar: check its code"
        )
    return x


def _checked_state(plant, values, what: str, allow_int: bool = False):
    """``values`` as a tuple of scalars, one per state, or a PlantError about ``what``."""
    n, names = len(plant.states), ", ".join(plant.states)
    if not isinstance(values, tuple) or type(values) is not tuple:
        raise PlantError(
            f"plant {plant.name!r}: its {what} returns {_describe_value(values)}, not a "
            f"tuple; check that it returns a tuple of {n} scalars, one per state ({names})"
        )
    if len(values) != n:
        raise PlantError(
            f"plant {plant.name!r}: its {what} returns {len(values)} values for the "
            f"{n} declared states ({names}); check that it returns one per state, in the "
            "order of the plant's states"
        )
    for name, x in zip(plant.states, values):
        ok = _is_float_scalar(x)
        if not ok and allow_int:
            try:
                ok = tuple(jnp.shape(x)) == () and bool(
                    jnp.issubdtype(jnp.result_type(x), jnp.integer)
                )
            except TypeError:
                ok = False
        if not ok:
            raise PlantError(
                f"plant {plant.name!r}: its {what} gives {name!r} as {_describe_value(x)}; "
                "expected a real float scalar: check its code (a state is a tuple of "
                "scalars; write 0.0, not 0, and index arrays down to scalars)"
            )
    return values


def _field(plant, p):
    """s, u ↦ f(s, u; p), its structure checked (at trace time)."""

    def f(s, u):
        return _checked_state(
            plant, _call(plant, "vector_field", plant.vector_field, s, u, p), "vector_field"
        )

    return f


def _output(plant, p):
    """s ↦ h(s; p), its shape checked (at trace time)."""
    m = plant.inputs
    shape = () if m == 1 else (m,)

    def h(s):
        y = _call(plant, "output", plant.output, s, p)
        if not _is_float_scalar(y, shape):
            want = "a float scalar" if m == 1 else f"a float array of shape ({m},)"
            raise PlantError(
                f"plant {plant.name!r}: its output returns {_describe_value(y)} for "
                f"{m} input{'s' if m > 1 else ''}; expected {want}, one component per input "
                f"(outputs {', '.join(plant.outputs)}): check its output function"
            )
        return jnp.asarray(y)

    return h


def _start(params, static, nominal):
    """The initial state s_0 of ``params.plant`` (docs/method.md), its structure checked."""
    plant = static.plant
    raw = _call(plant, "initial_state", plant.initial_state, nominal, params.plant)
    if isinstance(raw, list) or (hasattr(raw, "shape") and len(raw.shape) == 1):
        raw = tuple(raw[i] for i in range(len(raw)))  # the loop indexes any sequence
    raw = _checked_state(plant, raw, "initial_state", allow_int=True)
    given = params.initial
    return tuple(jnp.where(jnp.isnan(given[i]), raw[i], given[i]) for i in range(len(raw)))


def _gains(plant, ops, s, p, u0):
    """(values y^(j), gains ∂y^(j)/∂u) for j = 0..r at s under u0, by the cycle's
    derivations."""
    import jax

    _field(plant, p)(s, u0)  # the structure first, before any jvp sees it
    _output(plant, p)(s)

    def chain(u):
        return (*ops.output_chain(s, u, p), ops.output_top(s, u, p))

    what = "derivations of y (its Lie chain, or its closed_form)"
    if plant.inputs == 1:
        return _call(plant, what, jax.jvp, chain, (u0,), (jnp.ones_like(u0),))
    return _call(plant, what, chain, u0), _call(plant, what, jax.jacfwd(chain), u0)


def _poly_coefficients(lambdas: np.ndarray) -> np.ndarray:
    """(c_r, …, c_0) of Π_i (s + Λ_i) over the last axis (as backstepping's, in NumPy)."""
    poly = np.ones(lambdas.shape[:-1] + (1,))
    for i in range(lambdas.shape[-1]):
        zero = np.zeros(poly.shape[:-1] + (1,))
        shifted = np.concatenate([zero, poly * lambdas[..., i : i + 1]], -1)
        poly = np.concatenate([poly, zero], -1) + shifted
    return poly[..., 1:]


def first_force(raw: dict, lambdas, m: int) -> np.ndarray:
    """The first cycle's force Q_0 = Q̂(s_0, r_des,0), on the host.

    The model's force need for the backstepping block's first desired response (E_0 = 0;
    r_def,0 = r_des,0, as in every cycle before ``controller.start``).

    **Arguments:**

    - `raw`: a probe's outputs (``nominal``, ``values``, ``need_offset``, ``need_gain``),
        NumPy arrays with any leading batch shape.
    - `lambdas`: the kinematic poles Λ (1/time unit), shape (…, r + 1).
    - `m`: the number of inputs.

    **Returns:**

    Q_0 in the input unit: shape (…) for m = 1, (…, m) otherwise; not finite where a point
    cannot start.
    """
    coeffs = _poly_coefficients(np.asarray(lambdas, float))
    nominal, values = raw["nominal"], raw["values"]  # (…, r + 1[, m]), (…, r[, m])
    if m == 1:
        nominal, values = nominal[..., None], values[..., None]
    r = values.shape[-2]
    with np.errstate(all="ignore"):  # a point that cannot start gives NaN, not a warning
        r_des = nominal[..., r, :]
        for j in range(r):
            r_des = r_des + coeffs[..., r - 1 - j, None] * (nominal[..., j, :] - values[..., j, :])
        a, b = raw["need_offset"], raw["need_gain"]
        if m == 1:
            return a + b * r_des[..., 0]
        return a + np.einsum("...ij,...j->...i", b, r_des)


def _probe(params, key):
    """At the start of ``params.plant``: y_N^(0..r)(0), s_0, y^(0..r−1) and ∂y^(j)/∂u
    (j = 0..r) there under u = 0, and the model's force need (a, b) at s_0. Called for the
    model (its floor run's parameters) and for the exact plant: one program for both."""
    from fpijax._lie import derivations

    plant = key.plant
    ops = derivations(plant, key.closed_form)
    u0 = _zero_input(plant, params.simulation.dt.dtype)
    nominal = _nominal0(params, key)
    s = _start(params, key, nominal)
    values, gains = _gains(plant, ops, s, params.plant, u0)
    a, b = _call(plant, "force need (closed_form or derived)", ops.force_need, s, params.model)
    for name, fn in plant.traces.items():  # traced runs call these: their shape matters too
        _scalar(plant, f"trace {name!r}", _call(plant, f"trace {name!r}", fn, s, params.plant))
    return {
        "nominal": jnp.stack(nominal),
        "state": jnp.stack(s),
        "values": jnp.stack(values[: plant.order]),
        "gains": jnp.stack(gains),
        "need_offset": a,
        "need_gain": b,
    }


def _extended_gains(params, key):
    """∂y^(j)/∂u for j = 0..n (n states) of the model, by nested jvp of the declaration."""
    import jax

    from fpijax._lie import lie_chain

    plant, p = key.plant, params.model
    floor = params._replace(plant=p)
    s = _start(floor, key, _nominal0(floor, key))
    u0 = _zero_input(plant, params.simulation.dt.dtype)
    f, h = _field(plant, p), _output(plant, p)

    def chain(u):
        return lie_chain(h, lambda x: f(x, u), s, len(plant.states))

    if plant.inputs == 1:
        return jnp.stack(jax.jvp(chain, (u0,), (jnp.ones_like(u0),))[1])
    return jnp.stack(jax.jacfwd(chain)(u0))


def start_ok(params, static, axes) -> np.ndarray:
    """Whether each point of a batch can start: its exact plant's s_0 and Q_0 finite.

    **Arguments:**

    - `params`: a batched :class:`~fpijax._params.RunParams` of P points.
    - `static`: the batch's :class:`~fpijax._params.Static`.
    - `axes`: the vmap ``in_axes`` of `params` (a RunParams-shaped tree; None: shared).

    **Returns:**

    A NumPy bool array of shape (P,).
    """
    from fpijax._precision import enable_x64

    enable_x64()
    if getattr(static, "model", None) is not None:  # a model form: the plant's own force need
        params, axes = params._replace(model=params.plant), axes._replace(model=axes.plant)
    raw = _probe_batched_jit()(params, probe_key(static), axes)
    raw = {k: np.asarray(v) for k, v in raw.items()}
    force = first_force(raw, params.controller.lambdas, static.plant.inputs)
    finite = np.isfinite(raw["state"]).all(axis=-1)
    return finite & np.isfinite(force).reshape(finite.shape + (-1,)).all(axis=-1)


# ---------------------------------------------------------------------------------------
# Text
# ---------------------------------------------------------------------------------------


def _dname(plant, j: int, y: str | None = None) -> str:
    """The j-th derivative of the output, named: q2, q2', …, q2'''', q2^(5)."""
    if y is None:
        y = plant.outputs[0] if plant.inputs == 1 else "y"
    return y + ("'" * j if j <= 4 else f"^({j})")


def _gain_unit(plant, j: int) -> str:
    y, u, t = plant.unit("y"), plant.unit("u"), plant.unit("t")
    below = " ".join(x for x in (u, f"{t}^{j}" if (t and j > 1) else t if j == 1 else "") if x)
    if not below:
        return y
    if " " in below:
        below = f"({below})"
    return f"{y or '1'}/{below}"


def _fmt_array(x) -> str:
    x = np.asarray(x)
    if x.ndim == 0:
        return f"{float(x):.6g}"
    return "[" + ", ".join(_fmt_array(v) for v in x) + "]"


def _state_text(state: dict) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in state.items())


def _order_text(orders) -> str:
    if len(set(orders)) == 1:
        o = orders[0]
        return "none (the input does not reach the output)" if o is None else str(o)
    return "(" + ", ".join("none" if o is None else str(o) for o in orders) + ") per output"


def _order_detail(plant, ex: Examination) -> str:
    """Where the input first appears, per output, with the gain there."""
    parts = []
    r = plant.order
    for i, (name, o) in enumerate(zip(plant.outputs, ex.orders)):
        y = name if plant.inputs > 1 else _dname(plant, 0)
        if o is None:
            parts.append(f"the input does not reach {y}")
            continue
        g = ex.gains[o] if plant.inputs == 1 else ex.gains[o][i]
        where = "already appears" if o < r else "first appears"
        dn = _dname(plant, o, y)
        absent = "" if o < r else f" (d{_dname(plant, r, y)}/du = 0)"
        unit = _gain_unit(plant, o)
        parts.append(
            f"the input {where} in {dn}{absent}: d{dn}/du = {_fmt_array(g)}"
            f"{' ' + unit if unit else ''}, so its relative order is {o}"
        )
    return "; ".join(parts)
