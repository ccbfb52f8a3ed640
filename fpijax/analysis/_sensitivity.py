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
  its ``jnp.where`` tangents are selects, so a diverged point's masked cycles cannot poison them.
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

What the table and the tornado chart read (docs/method.md: σ means nothing without its floor):

- **Relative to the floor.** The exact-model floor run (every plant parameter at the
  model's value, plant-only ones at 0; the rest of the config as it is) is a second call of
  the same compiled program (no second compile; its run is a fraction of a second beside a
  compile of tens of seconds). For σ_d and σ_q,
  ``d_ratio[name][key]`` = ∂(rms σ / rms σ of the floor run)/∂ln p: "a 10 % error in p
  moves σ_d by 0.1 × d_ratio floors". For a ``plant.*`` key the floor does not move, so it
  is the raw derivative over the floor value; for ``model.*`` and the other sections the
  floor moves too and its own tangent is subtracted
  (d ln ratio = d ln σ − d ln σ_floor). The ratio uses the rms (smooth), where
  ``sigma_d_ratio`` of a run uses the max (not differentiable). ``error_rms`` has no floor
  in this sense and stays in its unit.
- **A model form** (``model.type`` other than ``plant.type``): the floor is the
  model controlling itself (:func:`fpijax.batch._form_floor.form_floor_config`), another
  plant type and so a second compiled program; its tangents are taken along the keys as
  the floor sees them (none along ``plant.*``, plant.X plus model.X along model.X).
- **Keys whose value is 0** (two_mass's b1 and b2, arm2's friction) have ∂/∂ln p = 0 by
  definition, which would read "no effect". Their bars and ranks use an absolute step
  instead: ``effect`` = ∂summary/∂p × ZERO_SCALE, with ZERO_SCALE = 1 in the key's own unit
  ("b1: ∂/∂p × 1 N s/m (value 0)"), the bar a key of value 1 would have. It matches
  ``fpijax rank``, which steps such a key by ±0.1 and ±0.5 of its unit where the others take
  ±10 % and ±50 %.
- The ranking is by |d_ratio| for σ_d and σ_q and by |effect| for the error.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._errors import ConfigError
from fpijax._jsonio import json_ready
from fpijax._precision import enable_x64
from fpijax._result import Result, draw
from fpijax._run_result import summary_to_python
from fpijax._units import summary_unit
from fpijax.batch._form_floor import form_floor_config, is_form
from fpijax.batch._grid import varied_key
from fpijax.config._config import Config
from fpijax.config._load import load_config, normalize_overrides
from fpijax.io._writers import writer


def plant_keys(config: Config) -> tuple[str, ...]:
    """Every ``plant.*`` parameter key of the config's plant type, in declaration order."""
    return tuple(f"plant.{k}" for k in config.plant_type.params)


SMOOTH_SUMMARIES = ("sigma_d_rms", "sigma_q_rms", "error_rms")
# The summaries read relative to the exact-model floor (module docstring).
FLOOR_RELATIVE = ("sigma_d_rms", "sigma_q_rms")
# The absolute step, in the key's own unit, that stands in for ∂/∂ln p at a key whose value
# is 0 (module docstring).
ZERO_SCALE = 1.0
def check_keys(keys: Sequence[str], config: Config, what: str = "keys") -> tuple[str, ...]:
    """Validate dotted keys that can be differentiated: continuous keys that do not shape
    the simulation (:func:`fpijax.batch._grid.varied_key`), each once."""
    if isinstance(keys, str) or not isinstance(keys, Sequence) or not keys:
        raise ConfigError(
            f"{what}: got {keys!r}; allowed: a non-empty list of dotted keys "
            "such as [plant.m1, plant.m2]"
        )
    out = []
    for key in keys:
        varied_key(key, config, what, kinds=("float",))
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


def floor_config(config: Config) -> Config:
    """The exact-model floor run of docs/method.md: every plant parameter at the model's value
    (a plant-only one, which the model form lacks, at 0); the rest as the config has it.
    For a model form, the model controlling itself."""
    if is_form(config):
        return form_floor_config(config)
    model = config.model
    return load_config(
        config,
        {
            f"plant.{name}": float(model[name]) if name in model else 0.0
            for name in config.plant_type.params
        }
    )


def internal_keys(keys: Sequence[str], config: Config) -> tuple[str, ...]:
    """``keys``, and ``plant.X`` for every ``model.X`` among them that lacks it: the floor
    run's tangent along model.X is that along model.X plus that along plant.X (plant =
    model there), so both ride in the one compiled program."""
    out = list(keys)
    for key in keys:
        section, name = key.split(".", 1)
        if section == "model" and name in config.plant_type.params and f"plant.{name}" not in out:
            out.append(f"plant.{name}")
    return tuple(out)


def floor_tangents(keys: Sequence[str], inner: Sequence[str], J_floor: np.ndarray) -> np.ndarray:
    """(S, K) tangents of the floor run's summaries along ``keys`` from the program's
    tangents at the floor point along ``inner`` (:func:`internal_keys`): 0 along plant.X
    (the floor sets the plant to the model), model.X's plus plant.X's along model.X, the
    key's own along any other."""
    out = np.zeros((J_floor.shape[0], len(keys)))
    for j, key in enumerate(keys):
        section, name = key.split(".", 1)
        if section == "plant":
            continue
        out[:, j] = J_floor[:, inner.index(key)]
        if section == "model" and f"plant.{name}" in inner:
            out[:, j] += J_floor[:, inner.index(f"plant.{name}")]
    return out


def form_floor_keys(keys: Sequence[str], config: Config) -> tuple[str, ...]:
    """The keys a model form's floor run (:func:`form_floor_config`) is differentiated
    along: none for ``plant.*`` (its plant is the model), plant.X and model.X for model.X
    (both are the model's X there), none for an ``initial.*`` of a state the model lacks
    (the floor drops it), the key itself otherwise."""
    out = []
    for key in keys:
        section, name = key.split(".", 1)
        if section == "plant" or (section == "initial" and name not in config.model_type.states):
            continue
        out.extend([f"plant.{name}", key] if section == "model" else [key])
    return tuple(dict.fromkeys(out))


def form_floor_tangents(keys: Sequence[str], inner: Sequence[str], J_floor: np.ndarray
                        ) -> np.ndarray:
    """(S, K) tangents of a model form's floor along ``keys`` from its program's tangents
    along ``inner`` (:func:`form_floor_keys`): 0 where the floor does not see the key,
    plant.X's plus model.X's along model.X, the key's own otherwise."""
    out = np.zeros((J_floor.shape[0], len(keys)))
    for j, key in enumerate(keys):
        section, name = key.split(".", 1)
        # A plant.X of inner is the model's X (from model.X), never the plant's key.
        if section == "plant" or key not in inner:
            continue
        out[:, j] = J_floor[:, inner.index(key)]
        if section == "model":
            out[:, j] += J_floor[:, inner.index(f"plant.{name}")]
    return out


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


_COMPILED: dict = {}


def compiled(jitted, cache_key, *args, static):
    """(``jitted`` lowered and compiled for ``args``, compile seconds); 0 s when this
    process compiled it already. Compiling ahead of the call separates the compile time
    from the run time in the timings and the progress lines."""
    import jax

    leaves, tree = jax.tree_util.tree_flatten(args)
    shapes = tuple((np.shape(leaf), str(np.asarray(leaf).dtype)) for leaf in leaves)
    key = (id(jitted), cache_key, static, tree, shapes)
    if key in _COMPILED:
        return _COMPILED[key], 0.0
    start = time.perf_counter()
    fn = jitted.lower(*args, static=static).compile()
    _COMPILED[key] = fn
    return fn, time.perf_counter() - start


def say(progress: bool, text: str, end: str = "\n") -> None:
    """A progress line on stderr (one line per stage: readable without a terminal too)."""
    if progress:
        print(text, end=end, file=sys.stderr, flush=True)


def jacobian(
    config: Config,
    keys: Sequence[str],
    names: Sequence[str] = SMOOTH_SUMMARIES,
    progress: bool = False,
):
    """(J (S, K) absolute derivatives, summary dict of NumPy scalars, J_floor (S, K) of the
    exact-model floor run along the same keys, its summary dict, timings) at the config's
    point. One compiled program runs twice: at the point, and at its floor; for a model
    form the floor (the model controlling itself) is a second program."""
    enable_x64()
    import jax
    import jax.numpy as jnp

    from fpijax._params import from_config

    keys, names = tuple(keys), tuple(names)
    form = is_form(config)
    inner = keys if form else internal_keys(keys, config)
    floor_cfg = floor_config(config)
    floor_inner = form_floor_keys(keys, config) if form else inner
    params, static = from_config(config)
    floor_params, floor_static = from_config(floor_cfg)
    values = jnp.asarray(base_values(config, inner))
    floor_values = jnp.asarray(base_values(floor_cfg, floor_inner))
    say(
        progress,
        f"sensitivity: compiling forward mode for {len(keys)} keys of "
        f"{config.plant_type.name} ({len(names)} summar{'y' if len(names) == 1 else 'ies'}, "
        f"{config.n_cycles} cycles)...",
        end=" ",
    )
    program, compile_seconds = compiled(
        jacobian_fn(inner, names), (inner, names), values, params, static=static
    )
    floor_program = program
    if form:  # the floor is another plant type: its own program
        floor_program, floor_seconds = compiled(
            jacobian_fn(floor_inner, names), (floor_inner, names), floor_values, floor_params,
            static=floor_static,
        )
        compile_seconds += floor_seconds
    say(progress, f"{compile_seconds:.1f} s" if compile_seconds else "compiled already")
    floor_text = (f"its floor ({config.model_type.name} controlling itself)" if form
                  else "its exact-model floor")
    say(
        progress,
        f"sensitivity: running {len(inner)} tangents through the scan, at the point and at "
        f"{floor_text}...",
        end=" ",
    )
    start = time.perf_counter()
    J, summary = jax.block_until_ready(program(values, params))
    J_floor, floor = jax.block_until_ready(floor_program(floor_values, floor_params))
    run_seconds = time.perf_counter() - start
    say(progress, f"{run_seconds:.1f} s")

    def numpy(d):
        return {k: np.asarray(v) for k, v in d.items()}

    J = np.asarray(J)[:, : len(keys)]
    if form:
        J_floor = form_floor_tangents(keys, floor_inner, np.asarray(J_floor))
    else:
        J_floor = floor_tangents(keys, inner, np.asarray(J_floor))
    timings = {"compile_seconds": compile_seconds, "run_seconds": run_seconds}
    return J, numpy(summary), J_floor, numpy(floor), timings


# ---------------------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------------------


@dataclass
class SensitivityResult(Result):
    """Local sensitivities at one point.

    The result protocol (:class:`fpijax._result.Result`): :meth:`table`, :meth:`to_dict`,
    :meth:`plot` and ``save(out, force=False)``, which writes sensitivity.json and
    sensitivity.png (:func:`write_sensitivity`).

    ``d_log[name][key]`` = ∂name/∂ln key (in the summary's unit, :meth:`unit`);
    ``d_abs[name][key]`` = ∂name/∂key (per unit of the key, ``config.unit(key)``);
    ``effect[name][key]`` = d_log, or for a key whose value is 0 ∂name/∂key × ZERO_SCALE;
    ``d_ratio[name][key]`` = ``effect`` of name over its exact-model floor (σ_d and σ_q
    only; dimensionless); ``values[name]`` the summaries themselves, ``floor[name]`` those
    of the floor run (for a model form: the model controlling itself); ``base[key]`` the
    key's value at the point.
    """

    config: Config
    keys: tuple[str, ...]
    values: dict[str, float]
    d_log: dict[str, dict[str, float]]
    d_abs: dict[str, dict[str, float]]
    base: dict[str, float]
    summary: dict[str, Any] = field(default_factory=dict, repr=False)
    timings: dict[str, float] = field(default_factory=dict, repr=False)
    floor: dict[str, float] = field(default_factory=dict)
    effect: dict[str, dict[str, float]] = field(default_factory=dict, repr=False)
    d_ratio: dict[str, dict[str, float]] = field(default_factory=dict, repr=False)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.d_log)

    def unit(self, name: str) -> str:
        """Unit of a summary: rad for σ_d and σ_q, the plant's output unit for error_rms."""
        return summary_unit(name, self.config.plant_type)

    @property
    def absolute(self) -> tuple[str, ...]:
        """The keys whose value is 0: their effect is per ZERO_SCALE of their unit."""
        return tuple(k for k in self.keys if self.base[k] == 0.0)

    @property
    def finite(self) -> bool:
        return all(
            math.isfinite(v)
            for row in (*self.d_log.values(), *self.d_abs.values())
            for v in row.values()
        )

    def reading(self, name: str) -> dict[str, float]:
        """What the chart and the ranking read for ``name``: d_ratio where the summary has
        a floor (σ_d, σ_q), else the effect (d_log, or the absolute step at a zero key)."""
        if name in self.d_ratio:
            return self.d_ratio[name]
        return self.effect.get(name) or self.d_log[name]

    def ranking(self, name: str = "sigma_d_rms") -> list[tuple[str, float]]:
        """(key, reading) pairs, largest |reading| first (ties keep the key order)."""
        row = self.reading(name)
        return sorted(row.items(), key=lambda kv: -abs(kv[1]))

    def step_text(self, key: str) -> str:
        """How a key's bar is taken: '∂/∂ln p', or '∂/∂p × 1 N s/m (value 0)'."""
        if key not in self.absolute:
            return "∂/∂ln p"
        unit = self.config.unit(key)
        return f"∂/∂p × {ZERO_SCALE:g} {unit} (value 0)".replace("  ", " ")

    def table(self, name: str | None = None) -> str:
        """The ranked table (by ``name``, default the first summary), one key a line: for
        σ_d and σ_q the change in floors and the raw change, for the error the raw change."""
        name = name or self.names[0]
        ranks = {n: {k: i + 1 for i, (k, _) in enumerate(self.ranking(n))} for n in self.names}
        width = max(len(k) for k in self.keys)
        key_units = {k: self.config.unit(k) for k in self.keys}
        uwidth = max(4, *(len(u) for u in key_units.values()))
        head = f"{'rank':>4}  {'parameter':<{width}}  {'value':>10} {'unit':<{uwidth}}"
        for n in self.names:
            if n in self.d_ratio:
                head += f"  {'d(' + n + '/floor)':>27}"
            head += f"  {'d ' + n + ' (' + (self.unit(n) or '-') + ')':>22}"
        lines = [head]
        for i, (key, _) in enumerate(self.ranking(name)):
            line = f"{i + 1:>4}  {key:<{width}}  {self.base[key]:>10.4g} {key_units[key]:<{uwidth}}"
            for n in self.names:
                if n in self.d_ratio:
                    line += f"  {self.d_ratio[n][key]:>+20.4e} ({ranks[n][key]:>2})"
                line += f"  {self.effect[n][key]:>+22.4e}"
            if key in self.absolute:
                line += f"  per {ZERO_SCALE:g} {key_units[key]}".rstrip() + " (value 0)"
            lines.append(line)
        notes = [
            "(d = ∂/∂ln p: the change for a relative change of p, so a 10 % error in p moves "
            "the summary by about 0.1 × d"
        ]
        if self.d_ratio:
            floors = ", ".join(
                f"{n} {self.floor[n]:.4g} {self.unit(n)}".rstrip() for n in self.d_ratio
            )
            notes.append(
                f"; d(x/floor) is d x in units of the exact-model floor run's x ({floors}): "
                "how many floors a 100 % relative change would add"
            )
        notes.append(
            f"; ranked by |{'d(' + name + '/floor)' if name in self.d_ratio else 'd ' + name}|"
            ", the rank in each column in parentheses)"
        )
        lines.append("".join(notes))
        for key in self.absolute:
            lines.append(
                f"{key} is 0 here, so its d/d ln p is 0 by definition; its row is "
                f"{self.step_text(key)}: the change for a step of {ZERO_SCALE:g} "
                f"{key_units[key]}".rstrip()
                + " (as fpijax rank steps it)"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain data (NaN as None): the point, the derivatives, the floor, the units and
        the rankings; what sensitivity.json holds."""
        return json_ready({
            "point": self.config.to_dict(),
            "d_log": self.d_log,
            "d_abs": self.d_abs,
            "effect": self.effect,
            "d_ratio": self.d_ratio,
            "values": self.values,
            "floor": self.floor,
            "absolute_step": {"keys": list(self.absolute), "scale": ZERO_SCALE},
            "units": {
                "summaries": {n: self.unit(n) for n in self.names},
                "keys": {k: self.config.unit(k) for k in self.keys},
                "d_ratio": "1 (floors per unit ln p)",
            },
            "ranking": {n: [k for k, _ in self.ranking(n)] for n in self.names},
            "diverged": bool(self.summary.get("diverged", False)),
            "timings": self.timings,
        })

    def plot(self, name: str | None = None, ax=None):
        """Tornado chart of the readings (drawn by :func:`fpijax.plots.plot_sensitivity`).

        **Arguments:**

        - `name`: a single summary's panel (default: one panel per summary).
        - `ax`: the axes of a single panel (the first summary's, unless `name`).

        **Returns:**

        The axes of the single panel, or the Figure of all panels.
        """
        return draw(self, name=name, ax=ax)


@writer(SensitivityResult, "sensitivity")
def write_sensitivity(result: SensitivityResult):
    """The files of the sensitivities (:meth:`SensitivityResult.save` writes them):
    sensitivity.png (:meth:`SensitivityResult.plot`), then sensitivity.json
    (:meth:`SensitivityResult.to_dict`)."""
    return {"sensitivity.json": result.to_dict()}, lambda: {"sensitivity": result.plot()}


def sensitivity(
    config: str | Path | Mapping | Config | None = None,
    *,
    keys: Sequence[str] | None = None,
    summaries: Sequence[str] = SMOOTH_SUMMARIES,
    progress: bool = False,
    **overrides,
) -> SensitivityResult:
    """Local sensitivities ∂summary/∂ln p at the config's point, by forward-mode autodiff,
    read against the exact-model floor for σ_d and σ_q (see the module docstring; for a
    model form, against the model controlling itself).

    **Arguments:**

    - `config`: a YAML path, a mapping or a :class:`~fpijax.Config` (None: the defaults).
    - `keys`: the dotted keys to differentiate along (default every ``plant.*`` parameter
      of the config's plant type); continuous keys that do not shape the simulation.
    - `summaries`: any of ``sigma_d_rms``, ``sigma_q_rms`` (rad), ``error_rms`` (the plant's
      output unit).
    - `progress`: print what is being done (compile, run) with its time, on stderr.
    - `**overrides`: dotted keys as ``section__key=value``, as in :func:`fpijax.run`
      (``fpijax.sensitivity(None, plant__m2=1.2)``).

    **Returns:**

    A :class:`SensitivityResult` (``d_log``, ``d_abs``, ``effect``, ``d_ratio``, ``values``,
    ``floor``; ``table()``, ``ranking()``, ``plot()``, ``save(out)``).
    """
    cfg = load_config(config, normalize_overrides(overrides))
    from fpijax._doctor import diagnose

    diagnose(cfg)  # every declaration checked before tracing: a broken one is named, not traced
    keys = check_keys(list(keys) if keys is not None else list(plant_keys(cfg)), cfg)
    names = check_summaries(summaries)
    start = time.perf_counter()
    J, summary, J_floor, floor_summary, stages = jacobian(cfg, keys, names, progress=progress)
    wall = time.perf_counter() - start
    base = base_values(cfg, keys)
    # Per key: ∂/∂ln p = p ∂/∂p, or ZERO_SCALE ∂/∂p where p = 0.
    scale = np.where(base == 0.0, ZERO_SCALE, base)
    d_abs = {n: {k: float(J[i, j]) for j, k in enumerate(keys)} for i, n in enumerate(names)}
    d_log = {
        n: {k: float(J[i, j] * base[j]) for j, k in enumerate(keys)} for i, n in enumerate(names)
    }
    effect = {
        n: {k: float(J[i, j] * scale[j]) for j, k in enumerate(keys)} for i, n in enumerate(names)
    }
    values = {n: float(summary[n]) for n in names}
    floor = {n: float(floor_summary[n]) for n in names}
    d_ratio = {}
    for i, n in enumerate(names):
        if n not in FLOOR_RELATIVE or not floor[n] > 0 or bool(floor_summary["diverged"]):
            continue
        ratio = values[n] / floor[n]
        d_ratio[n] = {
            k: float((J[i, j] - ratio * J_floor[i, j]) * scale[j] / floor[n])
            for j, k in enumerate(keys)
        }
    return SensitivityResult(
        cfg,
        keys,
        values,
        d_log,
        d_abs,
        {k: float(b) for k, b in zip(keys, base, strict=True)},
        summary_to_python(summary),
        {"wall_seconds": wall, "cycles": cfg.n_cycles, **stages},
        floor,
        effect,
        d_ratio,
    )
