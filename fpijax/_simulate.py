"""``fpijax.simulate``: one closed loop from declarations and values, beneath the config layer.

As diffrax's ``diffeqsolve`` takes its terms and solver, :func:`simulate` takes the plant,
the nominal trajectory, the adaptive law and the kinematic design as objects, and values for
their parameters, and returns a :class:`SimulationResult`. No name is looked up or
registered and no file is read or written: the compiled program is keyed on the objects.

A value left out takes its declaration's default, as a config would give it: a
``Param.default``, overridden by the plant's ``defaults`` for the controller, the simulation
and (for the plant's own nominal kind) the nominal; else the common defaults below, which
are those of ``fpijax keys`` (a test holds them equal to the config schema's). The model's
parameters default to the model declaration's, not to the plant values given.

The closed loop needs float64: the first computing call of a process where
``jax_enable_x64`` is off switches it on and says so (:mod:`fpijax._precision`).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from fpijax._errors import ConfigError, describe
from fpijax._form import floor_params, form_problem
from fpijax._kinematic import Kinematic
from fpijax._law import Law
from fpijax._names import RATIO_NAMES, SUMMARY_NAMES
from fpijax._nominal import Nominal
from fpijax._plant import Plant
from fpijax._precision import enable_x64
from fpijax._result import Result

#: The shared controller settings where neither the call nor the plant's
#: ``defaults["controller"]`` gives one (``fpijax keys``: controller.*).
CONTROLLER_DEFAULTS = {"Lambda": 20.0, "adaptive": True, "start": 1, "D": 1.0e4, "D_q": 1.0e3,
                       "response": "average"}
#: The simulation settings where neither the call nor the plant's ``defaults["simulation"]``
#: gives one (``fpijax keys``: simulation.*); dt, t_end and t_skip in the plant's time unit.
SIMULATION_DEFAULTS = {"dt": 1.0e-3, "t_end": 10.0, "substeps": 4, "t_skip": 0.0,
                       "error_limit": 1.0}
RESPONSES = ("average", "start")


@dataclass(frozen=True, eq=False)
class SimulationResult(Result):
    """One closed loop: what :func:`simulate` returns.

    **Attributes:**

    - `summary`: docs/method.md's summary names → 0-d arrays (``diverged`` a bool,
      ``overflow``/``overflow_q`` integers); with the floor also ``sigma_d_ratio``,
      ``sigma_q_ratio`` (NaN where the floor diverged) and ``floor_diverged``.
    - `traces`: trace name → array of shape (cycles,), or (cycles, m) for the m-vector
      signals of a plant with m > 1 inputs (``fpijax._names.trace_names``); None when
      simulated without traces.
    - `params`: the values used, every default filled in (``fpijax._params.RunParams``).
    - `static`: the program-determining settings (``fpijax._params.Static``): cycles,
      substeps, response and the declarations. ``fpijax._loop.closed_loop(params,
      static)`` is the same loop, to jit, vmap or differentiate.
    """

    summary: dict
    traces: dict | None
    params: Any
    static: Any

    @property
    def plant(self) -> Plant:
        """The exact plant's declaration."""
        return self.static.plant

    @property
    def model(self) -> Plant:
        """The declaration of the controller's model (the plant's unless a model form)."""
        return self.static.plant if self.static.model is None else self.static.model

    @property
    def nominal(self) -> Nominal:
        return self.static.nominal

    @property
    def law(self) -> Law:
        return self.static.law

    @property
    def kinematic(self) -> Kinematic:
        return self.static.kinematic

    @property
    def cycles(self) -> int:
        """N = round(t_end / dt), the number of control cycles."""
        return self.static.n_cycles

    def __repr__(self) -> str:
        return (f"SimulationResult(plant={self.plant.name!r}, law={self.law.name!r}, "
                f"cycles={self.cycles}, sigma_d_max={float(self.summary['sigma_d_max']):.6g})")

    def to_dict(self) -> dict:
        """The summary as Python numbers (``t_diverged`` NaN unless diverged) and the names
        of the declarations; the traces stay in :attr:`traces`."""
        return {
            "summary": {k: _python(k, v) for k, v in self.summary.items()},
            "cycles": self.cycles,
            "plant": self.plant.name, "model": self.model.name, "nominal": self.nominal.name,
            "law": self.law.name, "kinematic": self.kinematic.name,
        }

    def table(self) -> str:
        """The summary as aligned ``name  value`` lines."""
        values = self.to_dict()["summary"]
        width = max(map(len, values), default=0)
        return "\n".join(f"  {k:<{width}}  {_text(v)}" for k, v in values.items())


def simulate(
    plant: Plant,
    nominal: Nominal,
    *,
    law: Law,
    kinematic: Kinematic,
    model: Plant | None = None,
    plant_params: Mapping[str, float] | None = None,
    model_params: Mapping[str, float] | None = None,
    nominal_params: Mapping[str, Any] | None = None,
    law_params: Mapping[str, float] | None = None,
    kinematic_params: Mapping[str, float] | None = None,
    controller: Mapping[str, Any] | None = None,
    initial: Mapping[str, float | None] | None = None,
    dt: float | None = None,
    t_end: float | None = None,
    substeps: int | None = None,
    t_skip: float | None = None,
    error_limit: float | None = None,
    traces: bool = True,
    floor: bool = True,
    doctor: bool = True,
    closed_form: bool = True,
) -> SimulationResult:
    """Simulate one closed loop of ``plant`` tracking ``nominal``, controlled through its
    model by ``kinematic`` and ``law``.

    The same loop as ``fpijax.run`` of the same settings (its summaries to rounding: run
    takes them from the sweep's batched program), without a config.

    **Arguments:**

    - `plant`: the exact plant (a :class:`fpijax.Plant`, e.g. ``fpijax.plants.two_mass.PLANT``).
    - `nominal`: the trajectory to track (a :class:`fpijax.Nominal`, e.g.
      ``fpijax.nominals.vdp.NOMINAL`` or one from ``Nominal.from_function``).
    - `law`: the adaptive law (a :class:`fpijax.Law`, e.g. ``fpijax.laws.rotation.LAW``).
    - `kinematic`: the kinematic design (a :class:`fpijax.Kinematic`, e.g.
      ``fpijax.kinematics.backstepping.KINEMATIC``).
    - `model`: the declaration of the controller's model, if of another form than the
      plant (a model form, docs/method.md; same inputs, outputs and order, states taken by name).
    - `plant_params`: the exact plant's parameters, name → value (the rest: their defaults).
    - `model_params`: the model's parameters (default: the model declaration's defaults;
      plant-only ones do not exist in the model and stay at 0).
    - `nominal_params`: the nominal's parameters; for m > 1 a vector key may be a list of m.
    - `law_params`: the law's own parameters (``law.params``).
    - `kinematic_params`: the kinematic design's own parameters (``kinematic.params``).
    - `controller`: the shared controller settings: ``Lambda`` (1/time; one number, or r + 1
      where the design takes a list), ``D`` (unit of y^(r)), ``D_q`` (unit of u),
      ``adaptive`` (bool), ``start`` (first adaptive cycle) and ``response``
      (``"average"`` or ``"start"``).
    - `initial`: initial states by name (None: from the nominal, the plant's rule).
    - `dt`: the control cycle τ (the plant's time unit).
    - `t_end`: the horizon; N = round(t_end / dt) cycles.
    - `substeps`: RK4 substeps per cycle.
    - `t_skip`: the summaries cover the cycles with t_n >= t_skip.
    - `error_limit`: max_i |e0,i| above it is divergence (the output's unit).
    - `traces`: also return the per-cycle traces.
    - `floor`: also run the exact-model floor (docs/method.md: every plant parameter at the
      model's value; for a model form the model controlling itself) and give
      ``sigma_d_ratio``, ``sigma_q_ratio`` and ``floor_diverged``.
    - `doctor`: check the declarations at the initial state first, as ``run`` does
      (:func:`fpijax.diagnose`; a function nominal's C^r check included).
    - `closed_form`: use the plant's hand-derived derivations where it has them.

    **Returns:**

    A :class:`SimulationResult` (summary, traces, the values used and the declarations).

    **Raises:**

    - :class:`~fpijax.ConfigError`: a value or declaration that cannot be simulated, naming
      the argument (``plant_params['m2']: got -1.0; allowed: ...``).
    - :class:`~fpijax.PlantError`, :class:`~fpijax.NominalError`,
      :class:`~fpijax.LawError`, :class:`~fpijax.KinematicError`: what the doctor refuses.

    A validated config takes :func:`simulate_config`, which checks nothing twice.
    """
    params, static = build(
        plant, nominal, law=law, kinematic=kinematic, model=model, plant_params=plant_params,
        model_params=model_params, nominal_params=nominal_params, law_params=law_params,
        kinematic_params=kinematic_params, controller=controller, initial=initial, dt=dt,
        t_end=t_end, substeps=substeps, t_skip=t_skip, error_limit=error_limit,
        closed_form=closed_form,
    )
    return simulate_described(params, static, traces=traces, floor=floor, doctor=doctor)


def simulate_config(config, *, traces: bool = True, floor: bool = True, doctor: bool = True,
                    closed_form: bool = True) -> SimulationResult:
    """:func:`simulate` of a validated config: its description is built from the config's
    checked values (``fpijax._params.from_config``), never validated a second time.

    **Arguments:**

    - `config`: a validated :class:`~fpijax.Config` (:func:`fpijax.load_config`).
    - `traces`, `floor`, `doctor`, `closed_form`: as for :func:`simulate`.

    **Returns:**

    A :class:`SimulationResult`, the same numbers as :func:`simulate` of the config's values.
    """
    from fpijax._params import from_config

    enable_x64()  # before the first array: float64 (fpijax._precision)
    params, static = from_config(config, closed_form=closed_form)
    return simulate_described(params, static, traces=traces, floor=floor, doctor=doctor)


def simulate_described(params, static, *, traces: bool = True, floor: bool = True,
                       doctor: bool = True) -> SimulationResult:
    """The closed loop of a description already checked: what :func:`build` returns, or
    ``fpijax._params.from_config`` of a validated config. Nothing is validated here; the
    doctor still checks the declarations at their initial state (``doctor``).

    **Arguments:**

    - `params`, `static`: the :class:`~fpijax._params.RunParams` and
      :class:`~fpijax._params.Static` of one run.
    - `traces`, `floor`, `doctor`: as for :func:`simulate`.

    **Returns:**

    A :class:`SimulationResult`.
    """
    from fpijax._doctor import diagnose_params
    from fpijax._loop import closed_loop_jit

    if doctor:
        diagnose_params(params, static, exact="raise")
    summary, out = closed_loop_jit(params, static, traces=traces)
    summary = {k: summary[k] for k in SUMMARY_NAMES}  # docs/method.md's order, as run's
    if floor:
        summary.update(_ratios(summary, params, static, traces))
    return SimulationResult(summary, out, params, static)


def build(plant, nominal, *, law, kinematic, model=None, plant_params=None, model_params=None,
          nominal_params=None, law_params=None, kinematic_params=None, controller=None,
          initial=None, dt=None, t_end=None, substeps=None, t_skip=None, error_limit=None,
          closed_form=True):
    """The (RunParams, Static) :func:`simulate` runs, every default filled in and every value
    checked (same arguments; ConfigError naming the argument).

    **Returns:**

    ``(params, static)`` for ``fpijax._loop.closed_loop``: the same pytrees that
    ``fpijax._params.from_config`` builds from the equivalent config.
    """
    _check_declaration("plant", plant, Plant)
    _check_declaration("nominal", nominal, Nominal)
    _check_declaration("law", law, Law)
    _check_declaration("kinematic", kinematic, Kinematic)
    model = plant if model is None else model
    _check_declaration("model", model, Plant)
    problem = form_problem(plant, model)
    if problem:
        raise ConfigError(f"model: got plant {model.name!r}; it cannot be the model of plant "
                          f"{plant.name!r}: {problem}")
    m, r = plant.inputs, plant.order
    own = plant.defaults.get("controller", {})

    plant_values = _declared("plant_params", plant_params, plant.params, {},
                             f"plant {plant.name!r}")
    only = [k for k, v in model.params.items() if v.plant_only]
    model_values = _declared("model_params", model_params,
                             {k: v for k, v in model.params.items() if k not in only}, {},
                             f"the model {model.name!r}", plant_only=only)
    given = dict(plant.defaults.get("nominal", {}))
    mine = given.pop("kind", None) == nominal.name  # the plant's presets for its own kind
    length = m if (m > 1 and nominal.vector_keys) else 1
    nominal_values = _declared("nominal_params", nominal_params, nominal.params,
                               given if mine else {}, f"nominal {nominal.name!r}", length=length,
                               required=nominal.required)
    law_values = _declared("law_params", law_params, law.params, own, f"law {law.name!r}")
    kinematic_values = _declared("kinematic_params", kinematic_params, kinematic.params, own,
                                 f"kinematic design {kinematic.name!r}")
    shared = _controller(controller, own, law, kinematic, r)
    sim = _simulation(plant, dict(dt=dt, t_end=t_end, substeps=substeps, t_skip=t_skip,
                                  error_limit=error_limit))
    start = _initial(initial, plant)

    enable_x64()  # before the first array: float64 (fpijax._precision)
    import jax.numpy as jnp
    import numpy as np

    from fpijax._params import ControllerParams, RunParams, SimulationParams, Static

    def f(x):
        return jnp.asarray(x, dtype=float)

    shape = (m,) if length > 1 else ()
    params = RunParams(
        plant=plant.param_type(*(f(plant_values[k]) for k in plant.params)),
        model=model.param_type(*(f(model_values.get(k, 0.0)) for k in model.params)),
        nominal=nominal.param_type(*(f(np.broadcast_to(np.asarray(nominal_values[k], float),
                                                       shape)) for k in nominal.params)),
        controller=ControllerParams(
            lambdas=f(np.broadcast_to(np.asarray(shared["Lambda"], dtype=float), (r + 1,))),
            adaptive=jnp.asarray(shared["adaptive"]),
            start=jnp.asarray(shared["start"]),
            D=f(shared["D"]),
            D_q=f(shared["D_q"]),
            law=law.values_type(*(f(law_values[k]) for k in law.params)),
            kinematic=kinematic.values_type(*(f(kinematic_values[k]) for k in kinematic.params)),
        ),
        simulation=SimulationParams(f(sim["dt"]), f(sim["t_skip"]), f(sim["error_limit"])),
        initial=f([np.nan if start[k] is None else start[k] for k in plant.states]),
    )
    static = Static(sim["cycles"], sim["substeps"], shared["response"], law, plant, nominal,
                    kinematic, bool(closed_form), model=None if model is plant else model)
    return params, static


# ---------------------------------------------------------------------------------------
# The floor and the ratios (docs/method.md, "The floor and the significance ratio").
# ---------------------------------------------------------------------------------------


def _ratios(summary: dict, params, static, traces: bool) -> dict:
    """sigma_d_ratio, sigma_q_ratio and floor_diverged over the run's exact-model floor."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from fpijax._loop import closed_loop_jit

    if static.model is not None:  # a model form: the model controlling itself, its own program
        floor = closed_loop_jit(*floor_params(params, static), traces=False)[0]
    elif all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(params.plant),
                                                   jax.tree.leaves(params.model))):
        floor = summary  # the run is at the model's values: its own floor
    else:  # the same program (traces or not) at the model's values: nothing compiles again
        floor = closed_loop_jit(params._replace(plant=params.model), static, traces=traces)[0]
    diverged = floor["diverged"]
    out = {name: jnp.where(diverged, jnp.nan, summary[metric] / floor[metric])
           for name, metric in zip(RATIO_NAMES, ("sigma_d_max", "sigma_q_max"))}
    out["floor_diverged"] = jnp.asarray(diverged)
    return out


# ---------------------------------------------------------------------------------------
# Checking the arguments: every refusal names the argument and what it allows.
# ---------------------------------------------------------------------------------------


def _check_declaration(argument: str, value, cls: type) -> None:
    if not isinstance(value, cls):
        raise ConfigError(
            f"{argument}: got {describe(value)}; allowed: a fpijax.{cls.__name__} (the shipped "
            f"ones live in fpijax.{_SHIPPED[cls]})"
        )


_SHIPPED = {Plant: "plants, e.g. fpijax.plants.two_mass.PLANT",
            Nominal: "nominals, e.g. fpijax.nominals.vdp.NOMINAL",
            Law: "laws, e.g. fpijax.laws.rotation.LAW",
            Kinematic: "kinematics, e.g. fpijax.kinematics.backstepping.KINEMATIC"}


def _is_number(v) -> bool:
    """A real number (a 0-d NumPy or JAX array of one too), not a bool."""
    if isinstance(v, numbers.Real):
        return not isinstance(v, bool) and type(v).__name__ != "bool_"
    kind = getattr(getattr(v, "dtype", None), "kind", None)
    return getattr(v, "shape", None) == () and kind in ("f", "i", "u")


def _sequence(v) -> bool:
    """A list of values (a list, tuple or 1-d array), not one number or a string."""
    return not _is_number(v) and not isinstance(v, (str, bytes, Mapping)) \
        and hasattr(v, "__iter__")


def _number(where: str, value, allowed: str = "a finite number") -> float:
    if not _is_number(value) or not math.isfinite(float(value)):
        raise ConfigError(f"{where}: got {describe(value)}; allowed: {allowed}")
    return float(value)


def _mapping(argument: str, given) -> dict:
    if given is None:
        return {}
    if hasattr(given, "_asdict"):  # a NamedTuple such as plant.param_type(...)
        given = given._asdict()
    if not isinstance(given, Mapping):
        raise ConfigError(f"{argument}: got {describe(given)}; allowed: a mapping of names to "
                          "values")
    return dict(given)


def _declared(argument: str, given, params: Mapping, presets: Mapping, owner: str, *,
              length: int = 1, required=(), plant_only=()) -> dict:
    """name → value for every Param of ``params``: given, else the preset, else its default;
    each in its declared range (``length`` > 1: one number or a list of that many)."""
    given = _mapping(argument, given)
    for key in given:
        if key not in params:
            why = (" (it exists in the exact plant only: pass it in plant_params)"
                   if key in plant_only else "")
            raise ConfigError(
                f"{argument}[{describe(key)}]: not a parameter of {owner}{why}; allowed: "
                + (", ".join(params) or "none")
            )
    out = {}
    for key, param in params.items():
        where = f"{argument}[{key!r}]"
        if key in given:
            value = given[key]
        elif key in presets:
            value = presets[key]
        elif key in required or (_is_number(param.default) and math.isnan(param.default)):
            raise ConfigError(f"{where}: missing; {owner} has no default for it with this plant "
                              "(the scale is the plant's): give it")
        else:
            value = param.default
        values = list(value) if _sequence(value) and length > 1 else [value]
        if len(values) not in (1, length):
            raise ConfigError(f"{where}: got {describe(value)}; allowed: one number or a list "
                              f"of {length} (one per output)")
        for v in values:
            number = _number(where, v)
            problem = param.problem(number)
            if problem:
                raise ConfigError(f"{where}: got {describe(v)}; allowed: {problem}")
        out[key] = [float(v) for v in values] if len(values) > 1 else float(values[0])
    return out


def _controller(given, own: Mapping, law: Law, kinematic: Kinematic, r: int) -> dict:
    """The shared controller settings: given, else the plant's, else the common default."""
    given = _mapping("controller", given)
    for key in given:
        if key not in CONTROLLER_DEFAULTS:
            holder = ("law_params" if key in law.params else
                      "kinematic_params" if key in kinematic.params else None)
            owner = law if holder == "law_params" else kinematic
            why = f" (a parameter of {owner.name!r}: pass it in {holder})" if holder else ""
            raise ConfigError(f"controller[{describe(key)}]: not a shared controller setting"
                              f"{why}; allowed: {', '.join(CONTROLLER_DEFAULTS)}")
    value = {k: given.get(k, own.get(k, default)) for k, default in CONTROLLER_DEFAULTS.items()}
    out = dict(value)
    lam = value["Lambda"]
    if _sequence(lam):
        lam = list(lam)
        if not kinematic.lambda_list or len(lam) != r + 1:
            allowed = (f"one number or a list of r + 1 = {r + 1}" if kinematic.lambda_list
                       else f"one number ({kinematic.name!r} takes no list)")
            raise ConfigError(f"controller['Lambda']: got {describe(lam)}; allowed: {allowed}")
        out["Lambda"] = [_positive("controller['Lambda']", v) for v in lam]
    else:
        out["Lambda"] = _positive("controller['Lambda']", lam)
    for key in ("D", "D_q"):
        out[key] = _positive(f"controller[{key!r}]", value[key])
    if not isinstance(value["adaptive"], bool) and type(value["adaptive"]).__name__ != "bool_":
        raise ConfigError(f"controller['adaptive']: got {describe(value['adaptive'])}; allowed: "
                          "True or False")
    out["adaptive"] = bool(value["adaptive"])
    start = value["start"]
    if not _is_number(start) or start != int(start) or start < 0:
        raise ConfigError(f"controller['start']: got {describe(start)}; allowed: a whole number "
                          ">= 0 (the first adaptive cycle)")
    out["start"] = int(start)
    if value["response"] not in RESPONSES:
        raise ConfigError(f"controller['response']: got {describe(value['response'])}; allowed: "
                          + " or ".join(repr(x) for x in RESPONSES))
    return out


def _positive(where: str, value) -> float:
    number = _number(where, value, "a finite number > 0")
    if not number > 0:
        raise ConfigError(f"{where}: got {describe(value)}; allowed: a finite number > 0")
    return number


def _simulation(plant: Plant, given: dict) -> dict:
    """dt, t_end, substeps, t_skip, error_limit (given, else the plant's, else the common
    default) and the number of cycles, with the cross rules of a config."""
    own = plant.defaults.get("simulation", {})
    value = {k: own.get(k, d) if given[k] is None else given[k]
             for k, d in SIMULATION_DEFAULTS.items()}
    t = f" {plant.unit('t')}".rstrip()
    dt = _positive("dt", value["dt"])
    t_end = _number("t_end", value["t_end"])
    if not t_end >= dt:
        raise ConfigError(f"t_end: got {describe(value['t_end'])}; allowed: a number >= dt "
                          f"({dt!r}{t})")
    substeps = value["substeps"]
    if not _is_number(substeps) or substeps != int(substeps) or substeps < 1:
        raise ConfigError(f"substeps: got {describe(substeps)}; allowed: a whole number >= 1")
    cycles = int(round(t_end / dt))
    last = (cycles - 1) * dt
    t_skip = _number("t_skip", value["t_skip"])
    if not 0.0 <= t_skip <= last:
        raise ConfigError(f"t_skip: got {describe(value['t_skip'])}; allowed: a number >= 0 and "
                          f"<= the last cycle's time {last!r}{t}: summaries must cover a cycle")
    error_limit = _positive("error_limit", value["error_limit"])
    return {"dt": dt, "t_end": t_end, "substeps": int(substeps), "t_skip": t_skip,
            "error_limit": error_limit, "cycles": cycles}


def _initial(given, plant: Plant) -> dict:
    given = _mapping("initial", given)
    for key in given:
        if key not in plant.states:
            raise ConfigError(f"initial[{describe(key)}]: not a state of plant {plant.name!r}; "
                              "allowed: " + ", ".join(plant.states))
    return {k: None if given.get(k) is None else _number(f"initial[{k!r}]", given[k])
            for k in plant.states}


# ---------------------------------------------------------------------------------------
# Text
# ---------------------------------------------------------------------------------------


def _python(name: str, value):
    import numpy as np

    value = np.asarray(value)
    if value.dtype == bool:
        return bool(value)
    if value.dtype.kind in "iu":
        return int(value)
    v = float(value)
    return np.nan if math.isnan(v) else v  # the one np.nan object, as a run's summary


def _text(value) -> str:
    return f"{value:.6e}" if isinstance(value, float) else str(value)

