"""Parameter pytrees for one run, built from a validated :class:`~fpijax.config.Config`.

Arrays (anything a sweep may vary) live in :class:`RunParams`; the few shape- or
program-determining settings live in the hashable :class:`Static`, a static argument of the
jitted entry points. Plant and model parameters are the plant type's ``param_type``
NamedTuple; nominal parameters the Nominal declaration's.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from fpijax._content import check_unchanged


class ControllerParams(NamedTuple):
    """The controller's arrays: the shared keys and the selected declarations' own values."""

    lambdas: jnp.ndarray  # (r + 1,) 1/time, the kinematic design's poles Λ_i
    adaptive: jnp.ndarray  # bool
    start: jnp.ndarray  # int, first adaptive cycle
    D: jnp.ndarray  # augmentation norm of r (units of y^(r))
    D_q: jnp.ndarray  # augmentation norm of Q in σ_q (units of u)
    law: Any  # the selected law's own parameters (its Law.values_type)
    kinematic: Any  # the selected kinematic design's own parameters (its values_type)


class SimulationParams(NamedTuple):
    """The simulation's arrays (time unit of the plant)."""

    dt: jnp.ndarray  # control cycle τ (time unit)
    t_skip: jnp.ndarray  # summaries cover t_n ≥ t_skip
    error_limit: jnp.ndarray  # max_i |e0,i| above it is divergence


class RunParams(NamedTuple):
    """Everything array-valued that one closed-loop run needs."""

    plant: Any  # plant.param_type: the exact plant
    model: Any  # the model type's param_type: the approximate model (plant-only ones at 0)
    nominal: Any  # the nominal kind's parameters; (m,) leaves for vector keys when m > 1
    controller: ControllerParams
    simulation: SimulationParams
    initial: jnp.ndarray  # (len(states),) overrides of the initial state; NaN keeps it


class Static(NamedTuple):
    """Shape- and program-determining settings (hashable; a change recompiles)."""

    n_cycles: int
    substeps: int
    response: str  # "average" or "start"
    law: Any  # the Law declaration (hashed by identity)
    plant: Any  # the Plant declaration (hashed by identity)
    nominal: Any  # the Nominal declaration (hashed by identity)
    kinematic: Any  # the Kinematic declaration (hashed by identity)
    closed_form: bool = True  # use the plant's closed forms where it has them
    model: Any = None  # the model's Plant declaration where model.type differs (a model form)


def _f(x):
    return jnp.asarray(x, dtype=float)


def from_config(config, closed_form: bool = True) -> tuple[RunParams, Static]:
    """The parameter pytrees of one run.

    **Arguments:**

    - `config`: a validated :class:`~fpijax.Config`.
    - `closed_form`: use the plants' closed forms where they have them.

    **Returns:**

    (RunParams, Static): the arrays (floats at JAX's default float dtype, float64 once x64
    is on; Λ broadcast to (r + 1,), a vector nominal key to (m,) for m > 1), and the
    hashable settings.
    """
    plant_type, kind = config.plant_type, config.nominal_kind
    # A global a declaration reads, assigned since this process ran it: JAX's traced programs
    # hold the old value, so they are dropped (fpijax/_content.py).
    check_unchanged((plant_type, config.model_type, kind, config.law, config.kinematic))
    m, r = plant_type.inputs, plant_type.order
    names = plant_type.params
    plant = plant_type.param_type(*(_f(config.plant[k]) for k in names))
    model_type = config.model_type
    model = model_type.param_type(
        *(_f(config.model[k]) if k in config.model else _f(0.0) for k in model_type.params)
    )
    shape = (m,) if (m > 1 and kind.vector_keys) else ()
    nominal = kind.param_type(
        *(_f(np.broadcast_to(np.asarray(config.nominal[k], float), shape)) for k in kind.keys)
    )
    co, si = config.controller, config.simulation
    controller = ControllerParams(
        lambdas=_f(np.broadcast_to(np.asarray(co.Lambda, dtype=float), (r + 1,))),
        adaptive=jnp.asarray(co.adaptive),
        start=jnp.asarray(co.start),
        D=_f(co.D),
        D_q=_f(co.D_q),
        law=config.law.values_type(*(_f(co[k]) for k in config.law.params)),
        kinematic=config.kinematic.values_type(*(_f(co[k]) for k in config.kinematic.params)),
    )
    simulation = SimulationParams(_f(si.dt), _f(si.t_skip), _f(si.error_limit))
    initial = _f([np.nan if config.initial[k] is None else config.initial[k]
                  for k in plant_type.states])
    static = Static(config.n_cycles, si.substeps, co.response, config.law, plant_type, kind,
                    config.kinematic, closed_form,
                    model=None if model_type is plant_type else model_type)
    return RunParams(plant, model, nominal, controller, simulation, initial), static


def _field(key: str) -> tuple[str, str]:
    section, name = key.split(".")
    return section, "lambdas" if (section, name) == ("controller", "Lambda") else name


def _declared(node, name: str) -> str | None:
    """The ControllerParams dict (``law``/``kinematic``) holding a declaration's key."""
    if isinstance(node, ControllerParams) and name not in ControllerParams._fields:
        for holder in ("law", "kinematic"):
            if name in getattr(node, holder)._fields:
                return holder
        raise KeyError(f"controller.{name}: not a key of the selected law or kinematic design")
    return None


def _set_leaf(node, name: str, value):
    holder = _declared(node, name)
    if holder is None:
        return node._replace(**{name: value})
    return node._replace(**{holder: getattr(node, holder)._replace(**{name: value})})


def _get_leaf(node, name: str):
    holder = _declared(node, name)
    return getattr(node if holder is None else getattr(node, holder), name)


def mark_batched(axes: RunParams, key: str) -> RunParams:
    """Mark one dotted key as batched in a tree of vmap axes.

    **Arguments:**

    - `axes`: a RunParams-shaped tree of ``in_axes`` (None: shared).
    - `key`: the dotted key (``plant.m2``, ``controller.lam``, …).

    **Returns:**

    ``axes`` with ``key``'s leaf set to 0.

    **Raises:**

    - `KeyError` for a ``controller.*`` key of neither the selected law nor kinematic design.
    """
    section, name = _field(key)
    node = getattr(axes, section)
    return axes._replace(**{section: _set_leaf(node, name, 0)})


def replace_dotted(params: RunParams, key: str, value, batched: bool = False) -> RunParams:
    """Set one dotted key to an array value.

    **Arguments:**

    - `params`: the :class:`RunParams`.
    - `key`: the dotted key (``plant.m2``, ``controller.Lambda``, ``controller.lam``, …).
    - `value`: the value in the key's unit, cast to the leaf's dtype. A scalar per point
        fills every component of a vector leaf (all r + 1 levels of Λ, all m outputs of a
        nominal key).
    - `batched`: ``value`` has one leading batch axis (one value per point).

    **Returns:**

    ``params`` with that leaf replaced.

    **Raises:**

    - `KeyError` for a ``controller.*`` key of neither the selected law nor kinematic design.
    """
    section, name = _field(key)
    node = getattr(params, section)
    leaf = _get_leaf(node, name)
    value = jnp.asarray(value, dtype=leaf.dtype)
    if leaf.ndim == 1 and value.ndim == int(batched):
        value = jnp.broadcast_to(value[..., None], value.shape + leaf.shape)
    return params._replace(**{section: _set_leaf(node, name, value)})
