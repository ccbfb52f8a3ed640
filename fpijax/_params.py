"""Parameter pytrees for one run, built from a validated :class:`~fpijax.io._config.Config`.

Arrays (anything a sweep may vary) live in :class:`RunParams`; the few shape- or
program-determining settings live in the hashable :class:`Static`, a static argument of the
jitted entry points. Plant and model parameters are the plant type's ``param_type``
NamedTuple; nominal parameters the nominal kind's.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np


class ControllerParams(NamedTuple):
    lambdas: jnp.ndarray  # (r + 1,) 1/time, backstepping poles −Λ_i
    adaptive: jnp.ndarray  # bool
    start: jnp.ndarray  # int, first adaptive cycle
    lam: jnp.ndarray  # fraction λ of the full rotation angle
    D: jnp.ndarray  # augmentation norm of r (units of y^(r))
    D_q: jnp.ndarray  # augmentation norm of Q in σ_q (units of u)
    rfpt_K: jnp.ndarray  # RFPT offset K (units of y^(r))
    rfpt_B: jnp.ndarray  # RFPT gain B
    rfpt_A: jnp.ndarray  # RFPT sensitivity A (1/units of y^(r))


class SimulationParams(NamedTuple):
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
    law: str  # "rotation" or "rfpt"
    plant: Any  # the Plant declaration (hashed by identity)
    nominal: str  # nominal kind
    closed_form: bool = True  # use the plant's closed forms where it has them
    model: Any = None  # the model's Plant declaration where model.type differs (SPEC §9.2)


def _f(x):
    return jnp.asarray(x, dtype=float)


def from_config(config, closed_form: bool = True) -> tuple[RunParams, Static]:
    """Convert a validated config into (RunParams, Static)."""
    plant_type, kind = config.plant_type, config.nominal_kind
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
        lam=_f(co.lam),
        D=_f(co.D),
        D_q=_f(co.D_q),
        rfpt_K=_f(co.rfpt_K),
        rfpt_B=_f(co.rfpt_B),
        rfpt_A=_f(co.rfpt_A),
    )
    simulation = SimulationParams(_f(si.dt), _f(si.t_skip), _f(si.error_limit))
    initial = _f([np.nan if config.initial[k] is None else config.initial[k]
                  for k in plant_type.states])
    static = Static(config.n_cycles, si.substeps, co.response, co.law, plant_type, kind.name,
                    closed_form, model=None if model_type is plant_type else model_type)
    return RunParams(plant, model, nominal, controller, simulation, initial), static


def _field(key: str) -> tuple[str, str]:
    section, name = key.split(".")
    return section, "lambdas" if (section, name) == ("controller", "Lambda") else name


def mark_batched(axes: RunParams, key: str) -> RunParams:
    """In a RunParams-shaped tree of vmap axes (None: shared), set ``key``'s leaf to 0."""
    section, name = _field(key)
    node = getattr(axes, section)
    return axes._replace(**{section: node._replace(**{name: 0})})


def replace_dotted(params: RunParams, key: str, value, batched: bool = False) -> RunParams:
    """Set one dotted key (``plant.m2``, ``controller.Lambda``, ...) to an array value.

    With ``batched`` the value has one leading batch axis. A scalar per point fills every
    component of a vector leaf (all r + 1 levels of Λ, all m outputs of a nominal key).
    """
    section, name = _field(key)
    node = getattr(params, section)
    leaf = getattr(node, name)
    value = jnp.asarray(value, dtype=leaf.dtype)
    if leaf.ndim == 1 and value.ndim == int(batched):
        value = jnp.broadcast_to(value[..., None], value.shape + leaf.shape)
    return params._replace(**{section: node._replace(**{name: value})})
