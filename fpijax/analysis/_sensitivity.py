"""``fpijax.analysis._sensitivity``: local sensitivities of the smooth summaries (autodiff).

At the config's point, for every ``plant.*`` parameter p of the config's plant type (or the
keys asked for),

    d_log[summary][p] = ∂summary/∂ln p = p · ∂summary/∂p,

for the smooth summaries ``sigma_d_rms``, ``sigma_q_rms`` (rad) and ``error_rms`` (in the
plant's output unit: m for two_mass, mg/dL for bergman), so a value reads "change of the
summary per unit relative change of p" (a 1 % error in p moves the summary by about
0.01·d_log). The max summaries are not smooth and are not offered.

How it is computed, and what was chosen:

- ``jax.jacfwd`` through the whole ``lax.scan`` of :func:`fpijax._loop.closed_loop`: one
  tangent per key, all in one compiled program. Forward mode suits the shape of the problem
  (about ten inputs, three outputs, ten thousand cycles) and keeps no per-cycle tape, and
  its ``jnp.where`` tangents are selects, so the divergence freeze cannot poison them.
- The tangents are taken with respect to p itself (``d_abs``) and then scaled by p. That is
  the same number as differentiating in ln p, and it stays defined where p = 0 (two_mass's
  friction b1 = b2 = 0 in the paper preset): there d_log is exactly 0 by definition, and
  ``d_abs`` (per unit of p) is what tells whether a small friction would matter.
- An rms that is exactly 0 (one counted cycle of e0) has tangent 0, not NaN: the rms in
  :func:`fpijax._loop.finalize` is a double ``where`` around the √.
- Near the exact-model point the rms summaries sit on their discretisation floor and behave
  like a rounded cusp, √(floor² + (δ·slope)²): the derivative there is well defined and
  finite, but it holds only for relative changes below about floor/slope (often 1e-4); the
  tests compare it with central differences of matching step.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._jsonio import close_figure, json_ready
from fpijax._precision import enable_x64
from fpijax.io._config import Config, ConfigError, field_of, load_config, normalize_overrides


def plant_keys(config: Config) -> tuple[str, ...]:
    """Every ``plant.*`` parameter key of the config's plant type, in declaration order."""
    return tuple(f"plant.{k}" for k in config.plant_type.params)


SMOOTH_SUMMARIES = ("sigma_d_rms", "sigma_q_rms", "error_rms")
DIFFERENTIABLE_SECTIONS = ("plant", "model", "nominal", "controller", "simulation")
# Shape-setting or non-numeric keys have no derivative.
NOT_DIFFERENTIABLE = (
    "simulation.dt",
    "simulation.t_end",
    "simulation.substeps",
    "controller.adaptive",
    "controller.response",
    "controller.start",
    "controller.Lambda",
)


def summary_unit(name: str, plant) -> str:
    """Unit of a summary of a run of ``plant`` (a :class:`fpijax.Plant`): the angles σ_d,
    σ_q and φ in rad, the tracking error in the output's unit, the force in the input's,
    a ratio none ('')."""
    if name.endswith("_ratio"):
        return ""
    if name.startswith(("sigma_", "phi_")):
        return "rad"
    if name.startswith("error_"):
        return plant.unit("y")
    if name.startswith("force_"):
        return plant.unit("u")
    return ""


def check_keys(keys: Sequence[str], config: Config, what: str = "keys") -> tuple[str, ...]:
    """Validate dotted keys that can be differentiated (raises ConfigError)."""
    if isinstance(keys, str) or not isinstance(keys, Sequence) or not keys:
        raise ConfigError(
            f"{what}: got {keys!r}; allowed: a non-empty list of dotted keys "
            "such as [plant.m1, plant.m2]"
        )
    out = []
    for key in keys:
        if not isinstance(key, str) or "." not in key:
            raise ConfigError(f"{what}: got {key!r}; allowed: a dotted key like plant.m2")
        section = key.split(".")[0]
        spec = field_of(key, config)
        if section not in DIFFERENTIABLE_SECTIONS or spec is None or not spec.numeric:
            raise ConfigError(
                f"{what}: unknown key {key!r} for plant.type {config.plant_type.name!r}; "
                "allowed: numeric keys of "
                + ", ".join(DIFFERENTIABLE_SECTIONS)
                + f" (see `fpijax keys --plant {config.plant_type.name}`)"
            )
        if key in NOT_DIFFERENTIABLE or spec.kind == "int":
            raise ConfigError(
                f"{what}: {key} has no derivative (it is discrete or sets the "
                "shape of the simulation); allowed: any other numeric key"
            )
        if spec.kind != "float":
            raise ConfigError(
                f"{what}: {key} holds one value per output component; allowed: scalar numeric keys"
            )
        if key in out:
            raise ConfigError(f"{what}: {key} is listed twice")
        out.append(key)
    return tuple(out)


def check_summaries(names: Sequence[str], what: str = "summaries") -> tuple[str, ...]:
    if isinstance(names, str):
        names = [names]
    bad = [n for n in names if n not in SMOOTH_SUMMARIES]
    if bad or not names:
        raise ConfigError(
            f"{what}: got {list(names)!r}; allowed: any of "
            + ", ".join(SMOOTH_SUMMARIES)
            + " (the max summaries are not smooth)"
        )
    return tuple(names)


# ---------------------------------------------------------------------------------------
# The differentiable core (pure; the jitted entry point is built once per key set)
# ---------------------------------------------------------------------------------------


def set_values(params, keys: Sequence[str], values):
    """RunParams with each dotted key set to ``values[i]`` (a scalar array, maybe traced)."""
    from fpijax._params import replace_dotted

    for i, key in enumerate(keys):
        params = replace_dotted(params, key, values[i])
    return params


def summaries_at(values, params, static, keys: tuple[str, ...], names: tuple[str, ...]):
    """(vector of the named summaries, full summary dict) with ``keys`` set to ``values``."""
    import jax.numpy as jnp

    from fpijax._loop import closed_loop

    summary, _ = closed_loop(set_values(params, keys, values), static, traces=False)
    return jnp.stack([summary[n] for n in names]), summary


@functools.cache
def jacobian_fn(keys: tuple[str, ...], names: tuple[str, ...]):
    """Jitted ``(values (K,), params, static) → (J (S, K), summary)``: J[s, k] = ∂name_s/∂key_k
    (absolute), by ``jax.jacfwd`` through the scan. One compile per (keys, names, static)."""
    import jax

    def jac(values, params, static):
        f = functools.partial(summaries_at, params=params, static=static, keys=keys, names=names)
        return jax.jacfwd(f, has_aux=True)(values)

    return jax.jit(jac, static_argnames=("static",))


def base_values(config: Config, keys: Sequence[str]) -> np.ndarray:
    return np.array([float(config.get(k)) for k in keys])


def jacobian(config: Config, keys: Sequence[str], names: Sequence[str] = SMOOTH_SUMMARIES):
    """(J (S, K) absolute derivatives, summary dict of NumPy scalars) at the config's point."""
    enable_x64()
    import jax
    import jax.numpy as jnp

    from fpijax._params import from_config

    params, static = from_config(config)
    keys, names = tuple(keys), tuple(names)
    J, summary = jacobian_fn(keys, names)(jnp.asarray(base_values(config, keys)), params, static)
    J, summary = jax.block_until_ready((J, summary))
    return np.asarray(J), {k: np.asarray(v) for k, v in summary.items()}


# ---------------------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------------------


@dataclass
class SensitivityResult:
    """Local sensitivities at one point.

    ``d_log[name][key]`` = ∂name/∂ln key (in the summary's unit, :meth:`unit`);
    ``d_abs[name][key]`` = ∂name/∂key (per unit of the key, ``config.unit(key)``);
    ``values[name]`` the summaries themselves; ``base[key]`` the key's value at the point.
    """

    config: Config
    keys: tuple[str, ...]
    values: dict[str, float]
    d_log: dict[str, dict[str, float]]
    d_abs: dict[str, dict[str, float]]
    base: dict[str, float]
    summary: dict[str, Any] = field(default_factory=dict, repr=False)
    timings: dict[str, float] = field(default_factory=dict, repr=False)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.d_log)

    def unit(self, name: str) -> str:
        """Unit of a summary: rad for σ_d and σ_q, the plant's output unit for error_rms."""
        return summary_unit(name, self.config.plant_type)

    @property
    def finite(self) -> bool:
        return all(
            math.isfinite(v)
            for row in (*self.d_log.values(), *self.d_abs.values())
            for v in row.values()
        )

    def ranking(self, name: str = "sigma_d_rms") -> list[tuple[str, float]]:
        """(key, d_log) pairs, largest |∂name/∂ln p| first (ties keep the key order)."""
        row = self.d_log[name]
        return sorted(row.items(), key=lambda kv: -abs(kv[1]))

    def table(self, name: str | None = None) -> str:
        """The ranked table (by ``name``, default the first summary), one key a line."""
        name = name or self.names[0]
        ranks = {n: {k: i + 1 for i, (k, _) in enumerate(self.ranking(n))} for n in self.names}
        width = max(len(k) for k in self.keys)
        key_units = {k: self.config.unit(k) for k in self.keys}
        uwidth = max(4, *(len(u) for u in key_units.values()))
        head = f"{'rank':>4}  {'parameter':<{width}}  {'value':>10} {'unit':<{uwidth}}"
        for n in self.names:
            head += f"  {'d ' + n + '/d ln p':>24}"
        lines = [head]
        zero_based = []
        for i, (key, _) in enumerate(self.ranking(name)):
            line = f"{i + 1:>4}  {key:<{width}}  {self.base[key]:>10.4g} {key_units[key]:<{uwidth}}"
            for n in self.names:
                line += f"  {self.d_log[n][key]:>+17.4e} ({ranks[n][key]:>2})"
            lines.append(line)
            if self.base[key] == 0.0:
                zero_based.append(key)
        units = ", ".join(f"{n} in {self.unit(n) or '-'}" for n in self.names)
        lines.append(
            f"(per unit ln p: {units}; ranked by |d {name}/d ln p|; the rank in each "
            "column in parentheses)"
        )
        for key in zero_based:
            per = f"per {key_units[key]}" if key_units[key] else f"per unit of {key}"
            lines.append(
                f"{key} is 0 here, so its d/d ln p is 0 by definition; {per}: "
                + ", ".join(f"d {n}/dp = {self.d_abs[n][key]:+.4e}" for n in self.names)
            )
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {
            "point": self.config.to_dict(),
            "d_log": self.d_log,
            "d_abs": self.d_abs,
            "values": self.values,
            "units": {
                "summaries": {n: self.unit(n) for n in self.names},
                "keys": {k: self.config.unit(k) for k in self.keys},
            },
            "ranking": {n: [k for k, _ in self.ranking(n)] for n in self.names},
            "diverged": bool(self.summary.get("diverged", False)),
            "timings": self.timings,
        }

    def plot(self, name: str | None = None, ax=None):
        """Tornado chart of d_log (one panel per summary, or the one named on ``ax``)."""
        if name is not None or ax is not None:
            return plot_tornado(self, name or self.names[0], ax=ax)
        return tornado_figure(self)

    def save(self, out: str | Path, force: bool = False) -> Path:
        """Write ``sensitivity.json`` and ``sensitivity.png`` to ``out``."""
        from fpijax.io._results import prepare_directory, write_figure, write_json

        out = Path(out)
        prepare_directory(out, force)
        fig = self.plot()
        write_figure(out / "sensitivity.png", fig)
        close_figure(fig)
        write_json(out / "sensitivity.json", json_ready(self.to_dict()))
        return out


# ---------------------------------------------------------------------------------------
# Plots (matplotlib; each takes ax= and returns what it drew, as in fpijax.plots)
# ---------------------------------------------------------------------------------------

_SYMBOLS = {"sigma_d_rms": "$\\sigma_d$", "sigma_q_rms": "$\\sigma_q$", "error_rms": "$e_0$"}


def _axis_label(name: str, unit: str) -> str:
    symbol = _SYMBOLS.get(name)
    what = f"$\\partial\\,$rms {symbol} / $\\partial \\ln p$" if symbol else f"d {name} / d ln p"
    return f"{what} ({unit or '-'})"


def plot_tornado(result: SensitivityResult, name: str = "sigma_d_rms", ax=None):
    """Tornado chart: signed ∂name/∂ln p per key, the largest |value| on top. Returns ax."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 0.35 * len(result.keys) + 1.4), layout="constrained")
    ranked = result.ranking(name)
    labels = [k for k, _ in ranked][::-1]
    vals = np.array([v for _, v in ranked][::-1])
    colors = ["C3" if v > 0 else "C0" for v in vals]
    ax.barh(np.arange(vals.size), vals, color=colors, height=0.7)
    ax.set_yticks(np.arange(vals.size), labels)
    ax.axvline(0.0, color="0.3", lw=0.8)
    ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 2))
    unit = result.unit(name)
    ax.set(
        xlabel=_axis_label(name, unit),
        title=f"{name} = {result.values[name]:.3e} {unit}".rstrip(),
    )
    ax.grid(axis="x", color="0.9", lw=0.6)
    ax.set_axisbelow(True)
    return ax


def tornado_figure(result: SensitivityResult):
    """One tornado panel per summary, side by side; returns the Figure."""
    import matplotlib.pyplot as plt

    n = len(result.names)
    fig, axes = plt.subplots(
        1, n, figsize=(5.2 * n, 0.35 * len(result.keys) + 1.8), layout="constrained", squeeze=False
    )
    for ax, name in zip(axes.ravel(), result.names, strict=True):
        plot_tornado(result, name, ax=ax)
    fig.suptitle(
        f"{result.config.name} ({result.config.plant_type.name}): local sensitivities at the "
        "config's point (red: the summary grows with p)"
    )
    return fig


def sensitivity(
    config: str | Path | Mapping | Config | None = None,
    *,
    keys: Sequence[str] | None = None,
    summaries: Sequence[str] = SMOOTH_SUMMARIES,
    **overrides,
) -> SensitivityResult:
    """Local sensitivities ∂summary/∂ln p at the config's point, by forward-mode autodiff.

    ``keys`` defaults to every ``plant.*`` parameter of the config's plant type; keyword
    overrides use ``section__key`` as in :func:`fpijax.run`
    (``fpijax.sensitivity(None, plant__m2=1.2)``).
    """
    cfg = load_config(config, normalize_overrides(overrides))
    keys = check_keys(list(keys) if keys is not None else list(plant_keys(cfg)), cfg)
    names = check_summaries(summaries)
    start = time.perf_counter()
    J, summary = jacobian(cfg, keys, names)
    wall = time.perf_counter() - start
    base = base_values(cfg, keys)
    d_abs = {n: {k: float(J[i, j]) for j, k in enumerate(keys)} for i, n in enumerate(names)}
    d_log = {
        n: {k: float(J[i, j] * base[j]) for j, k in enumerate(keys)} for i, n in enumerate(names)
    }
    values = {n: float(summary[n]) for n in names}
    from fpijax.io._results import summary_to_python

    return SensitivityResult(
        cfg,
        keys,
        values,
        d_log,
        d_abs,
        {k: float(b) for k, b in zip(keys, base, strict=True)},
        summary_to_python(summary),
        {"wall_seconds": wall, "cycles": cfg.n_cycles},
    )
