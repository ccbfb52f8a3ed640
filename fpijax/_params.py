"""Parameter pytrees for one run, built from a :class:`fpijax.io._config.Config`.

Arrays (anything a sweep may vary) live in :class:`RunParams`; the few shape-determining
settings live in the hashable :class:`Static`, which is a static argument of the jitted
entry points.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from fpijax.io._config import Config
from fpijax._nominal import NominalParams
from fpijax.plants.two_mass import PlantParams


class ControllerParams(NamedTuple):
    lambdas: jnp.ndarray  # (5,) 1/s, backstepping poles −Λ_i
    adaptive: jnp.ndarray  # bool
    start: jnp.ndarray  # int, first adaptive cycle
    lam: jnp.ndarray  # fraction of the full rotation angle
    D: jnp.ndarray  # m/s⁴, augmentation norm of r
    D_q: jnp.ndarray  # N, augmentation norm of Q in σ_q


class SimulationParams(NamedTuple):
    dt: jnp.ndarray  # s, control cycle τ
    t_skip: jnp.ndarray  # s, summaries cover t_n ≥ t_skip
    error_limit: jnp.ndarray  # m, |e0| above it is divergence


class RunParams(NamedTuple):
    """Everything array-valued that one closed-loop run needs."""

    plant: PlantParams
    model: PlantParams  # frictionless: b1 = b2 = 0
    nominal: NominalParams
    controller: ControllerParams
    simulation: SimulationParams
    initial: jnp.ndarray  # (4,) overrides of (q1, q2, v1, v2); NaN keeps SPEC's default


class Static(NamedTuple):
    """Shape-determining settings (hashable; a change recompiles)."""

    n_cycles: int
    substeps: int
    response: str  # "average" or "start"


def _f(x):
    return jnp.asarray(x, dtype=float)


def from_config(config: Config) -> tuple[RunParams, Static]:
    """Convert a validated config into (RunParams, Static)."""
    pl, mo, no, co, si = (
        config.plant,
        config.model,
        config.nominal,
        config.controller,
        config.simulation,
    )
    plant = PlantParams(*(_f(getattr(pl, f)) for f in PlantParams._fields))
    model = PlantParams(
        *(_f(getattr(mo, f)) if f not in ("b1", "b2") else _f(0.0) for f in PlantParams._fields)
    )
    nominal = NominalParams(*(_f(getattr(no, f)) for f in NominalParams._fields))
    lambdas = np.broadcast_to(np.asarray(co.Lambda, dtype=float), (5,))
    controller = ControllerParams(
        lambdas=_f(lambdas),
        adaptive=jnp.asarray(co.adaptive),
        start=jnp.asarray(co.start),
        lam=_f(co.lam),
        D=_f(co.D),
        D_q=_f(co.D_q),
    )
    simulation = SimulationParams(_f(si.dt), _f(si.t_skip), _f(si.error_limit))
    init = config.initial
    initial = _f([np.nan if v is None else v for v in (init.q1, init.q2, init.v1, init.v2)])
    static = Static(config.n_cycles, si.substeps, co.response)
    return RunParams(plant, model, nominal, controller, simulation, initial), static


def _field(key: str) -> tuple[str, str]:
    section, name = key.split(".")
    return section, "lambdas" if (section, name) == ("controller", "Lambda") else name


def mark_batched(axes: RunParams, key: str) -> RunParams:
    """In a RunParams-shaped tree of vmap axes (None: shared), set ``key``'s leaf to 0."""
    section, name = _field(key)
    node = getattr(axes, section)
    return axes._replace(**{section: node._replace(**{name: 0})})


def replace_dotted(params: RunParams, key: str, value) -> RunParams:
    """Set one dotted key (``plant.m2``, ``controller.Lambda``, ...) to an array value.

    ``value`` may carry leading batch dimensions; ``controller.Lambda`` broadcasts a common
    Λ to all five levels.
    """
    section, name = key.split(".")
    node = getattr(params, section)
    value = jnp.asarray(value, dtype=getattr(node, name).dtype)
    if (section, name) == ("controller", "Lambda"):
        name = "lambdas"
        if value.shape[-1:] != (5,):
            value = jnp.broadcast_to(value[..., None], value.shape + (5,))
    return params._replace(**{section: node._replace(**{name: value})})
