"""The plant contract (docs/method.md): a plant is declared once, and everything else is derived.

A :class:`Plant` names its states, its input/output count m and relative order r, its
parameters (each a :class:`Param` with default, unit and allowed range), its vector field
s' = f(s, u; p) and output y = h(s; p), and how it starts from the nominal trajectory.
From that single declaration fpijax derives the config schema and its validation, the
``fpijax keys`` listing, units on axes and in outputs, the sweepable keys, the model
section, the Lie chain, the model's force need and the traces.

Conventions, chosen so that a batch of grid points stays a structure of arrays:
- a state is a tuple of scalars, one per state name;
- for m = 1 the input u and output y are scalars; for m > 1 they are arrays of shape (m,);
- ``p`` is a NamedTuple of scalars (:attr:`Plant.param_type`), with attribute access.

This module imports no JAX: declaring a plant, validating a config and ``fpijax keys``
stay fast.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from dataclasses import fields as fields_of
from types import MappingProxyType
from typing import Any, NamedTuple

from fpijax._pickling import reduce_declaration, values_of


@dataclass(frozen=True)
class Param:
    """One declared parameter: its default, unit and allowed range.

    The parameters of a plant, an adaptive law, a kinematic design and a nominal are each a
    `Param`. From it fpijax derives the config key's validation (a refusal names the key,
    the value and this range), its unit in outputs and on plot axes, its sweep axis and its
    `fpijax keys` row.

    **Arguments:**

    - `default`: the value a config that leaves the key out gets, in `unit`. In a law's or
        kinematic design's parameter, NaN means no global default: the plant's section
        defaults or the config must give it.
    - `unit`: the unit as text (`"kg"`, `"N/m^3"`; `""` for a pure number). A law's,
        kinematic design's or nominal's unit may hold placeholders for the plant's units:
        `{y}` (output), `{u}` (input), `{t}` (time), `{r}` (y^(r)), `{s}` (y^(r−1)); a
        nominal's only `{y}` and `{t}`.
    - `low`, `high`: the allowed range, inclusive, both finite, `low < high`.
    - `doc`: one line on what the parameter is (`fpijax keys`).
    - `positive`: `low` is exclusive (a mass, a length: `low = 0` excluded).
    - `plant_only`: the parameter exists in the exact plant alone; the model lacks it and
        holds it at 0, as two_mass's friction `b1`, `b2`.

    **Raises:**

    - `ValueError` if the range is not finite with `low < high`, or `default` lies outside it.
    """

    default: float
    unit: str
    low: float
    high: float
    doc: str = ""
    positive: bool = False
    plant_only: bool = False

    def __post_init__(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"Param range must be finite with low < high, got {self.range_text}")
        if self.problem(self.default):
            raise ValueError(f"default {self.default!r} outside {self.range_text}")

    @property
    def range_text(self) -> str:
        """The allowed range as an interval, ``[low, high]`` or ``(low, high]``."""
        left = "(" if self.positive else "["
        return f"{left}{self.low:g}, {self.high:g}]"

    def problem(self, value: float) -> str | None:
        """Whether ``value`` (in the parameter's unit) is allowed.

        **Returns:**

        None if it is allowed, else the text of what is (``"a number in [0, 1e4] kg"``).
        """
        too_low = value <= self.low if self.positive else value < self.low
        if too_low or value > self.high:
            return f"a number in {self.range_text} {self.unit}".rstrip()
        return None


def _default_initial(plant: Plant):
    """States (y, y', …, y^(r−1)) per output component: x = y_N(0), v = y_N'(0), …"""

    def initial(nominal, p):
        out = []
        for j in range(plant.order):
            y = nominal[j]
            out.extend([y] if plant.inputs == 1 else [y[i] for i in range(plant.inputs)])
        return tuple(out)

    return initial


@dataclass(frozen=True, eq=False)
class Plant:
    """A plant type: the exact plant's equations, and the model's (docs/method.md).

    Hashable by identity, so it can be a static argument of ``jax.jit``: the compiled
    program is keyed on the object, never on its name. Selected by ``plant.type``: by name
    once registered (``fpijax.register``, or the entry-point group ``fpijax.plants``), or
    passed as the object in a Python config.

    **Arguments:**

    - `name`: the ``plant.type`` that selects it.
    - `states`: the state names, in the order of the state tuple (also the ``initial.*``
        keys and the trace names).
    - `order`: the relative order r of every output in the input (r ≥ 1): the input first
        appears in y^(r).
    - `params`: parameter name → :class:`Param`: the ``plant.*`` and ``model.*`` keys.
    - `vector_field`: ``f(s, u, p) -> tuple``, the state derivatives (state unit per time
        unit), with ``s`` a tuple of scalars (one per state), ``u`` a scalar for m = 1 or
        shape (m,) otherwise, and ``p`` the parameters as ``p.<name>``.
    - `output`: ``h(s, p) -> y``, a scalar for m = 1, shape (m,) otherwise (output unit).
    - `inputs`: m, the number of inputs and of outputs (square systems); default 1.
    - `outputs`: the names of the m output components (trace names ``<name>_nominal``);
        default ``("y",)``.
    - `initial_state`: ``(nominal, p) -> tuple`` of states, where ``nominal`` is
        (y_N, y_N', …, y_N^(r)) at t = 0 and ``p`` holds the **exact plant's** parameters
        (the plant starts where it really is; ``initial.*`` overrides components).
        Default: (y_N, …, y_N^(r−1)) component-wise, for plants whose states are the
        output and its derivatives.
    - `units`: the units of the states, output, input and time: keys the state names,
        ``"y"``, ``"u"`` and ``"t"`` (undeclared ones read as ``""``).
    - `defaults`: the plant's defaults of the other sections: ``{"nominal": {"kind": ...,
        ...}, "controller": {...}, "simulation": {...}}``.
    - `vdp_offset`: optional ``p -> offset`` (output unit) added to a nominal that uses the
        plant's offset, so that y_N is measured from the rest position (two_mass: l2).
    - `traces`: extra trace name → ``fn(s, p)``, a scalar per cycle (two_mass:
        spring1_elongation); the names must not be state names.
    - `closed_form`: optional hand-derived derivations (:class:`ClosedForm`), used instead
        of autodiff where present (the contract tests hold the shipped ones equal to it).
    - `doc`: one line on what the plant is (``fpijax keys``).

    Derived at construction: `param_type`, the NamedTuple type of ``p`` (one field per
    parameter, in declaration order).

    **Raises:**

    - `ValueError` if `order` or `inputs` is below 1, `outputs` does not name m components,
        a trace name is a state name, or `initial_state` is left out while the states are
        not the m outputs and their first r − 1 derivatives.
    """

    name: str
    states: tuple[str, ...]
    order: int
    params: Mapping[str, Param]
    vector_field: Callable
    output: Callable
    inputs: int = 1
    outputs: tuple[str, ...] = ("y",)
    initial_state: Callable | None = None
    units: Mapping[str, str] = field(default_factory=dict)
    defaults: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    vdp_offset: Callable | None = None
    traces: Mapping[str, Callable] = field(default_factory=dict)
    closed_form: Any = None
    doc: str = ""

    def __post_init__(self):
        if self.order < 1 or self.inputs < 1:
            raise ValueError(f"plant {self.name!r}: order and inputs must be >= 1")
        if len(self.outputs) != self.inputs:
            raise ValueError(f"plant {self.name!r}: give one output name per input")
        clash = set(self.states) & set(self.traces)
        if clash:
            raise ValueError(f"plant {self.name!r}: trace names {clash} clash with states")
        fields = [(name, Any) for name in self.params]
        param_type = NamedTuple(f"{_camel(self.name)}Params", fields)
        object.__setattr__(self, "param_type", values_of(param_type, self, "param_type"))
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))
        if self.initial_state is None:
            if len(self.states) != self.order * self.inputs:
                raise ValueError(
                    f"plant {self.name!r}: give initial_state (the default needs the states "
                    "to be the outputs and their first r − 1 derivatives)"
                )
            object.__setattr__(self, "initial_state", _default_initial(self))

    def __reduce__(self):
        # Shipped: by reference; else by value (fpijax/_pickling.py). The default
        # initial_state closes over the plant itself, so it travels as None and is made again.
        fields = {f.name: getattr(self, f.name) for f in fields_of(self)}
        if getattr(self.initial_state, "__qualname__", "") == "_default_initial.<locals>.initial":
            fields["initial_state"] = None
        return reduce_declaration(self, fields)

    def __repr__(self) -> str:
        return f"Plant({self.name!r}, m={self.inputs}, r={self.order})"

    @property
    def model_params(self) -> tuple[str, ...]:
        """The parameters the approximate model has (all but the plant-only ones)."""
        return tuple(k for k, v in self.params.items() if not v.plant_only)

    @property
    def output_traces(self) -> tuple[str, ...]:
        """The output components that are not states (traced under their own names)."""
        return tuple(o for o in self.outputs if o not in self.states and o not in self.traces)

    def unit(self, what: str) -> str:
        """The unit of a state name, ``"y"``, ``"u"`` or ``"t"`` (``""`` if undeclared)."""
        return self.units.get(what, "")


class ClosedForm(NamedTuple):
    """Hand-derived derivations of a plant, used instead of the autodiff ones.

    The cycle otherwise derives these from the plant's `vector_field` and `output` by
    nested ``jax.jvp`` (fpijax/_lie.py); a closed form is welcome for speed, and the
    contract tests hold the shipped ones equal to the derived ones. In every function ``s``
    is the state tuple, ``u`` the held input (a scalar for m = 1, shape (m,) otherwise) and
    ``p`` the parameters as ``p.<name>``.

    **Arguments:**

    - `output_chain`: ``output_chain(s, u, p) -> (y, y', …, y^(r−1))`` under the held input.
    - `output_top`: ``output_top(s, u, p) -> y^(r)``.
    - `force_need`: ``force_need(s, p) -> (a, b)`` with Q̂(s, r) = a + b·r the model's force
        need at the model parameters ``p``: ``a`` in the input unit, ``b`` in input unit per
        unit of y^(r); for m > 1, ``a`` has shape (m,) and ``b`` shape (m, m).
    - `chain_slope`: ``chain_slope(p) -> ∂y^(r−1)/∂u``, where y^(r−1) is affine in u with a
        slope that depends on ``p`` alone (two_mass: b1/(m1·m2)); or None, and the cycle
        evaluates y^(r−1)(s_n, Q_n) afresh.
    """

    output_chain: Callable
    output_top: Callable
    force_need: Callable
    chain_slope: Callable


def _camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.replace("-", "_").split("_")) or "Plant"
