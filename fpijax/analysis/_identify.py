"""``fpijax.analysis._identify``: fit the controller's model to the plant from the metric.

The "true" system is the config's ``plant``; the fit starts from the config's ``model`` and
moves the ``model.*`` keys named in the ``identify:`` section (any parameter of the model
form of the config's plant type, ``plant.model_params``) to minimise a loss computed
from the closed loop alone, by gradient descent with optax through the whole simulation::

    identify:
      params: [model.m2, model.kc]   # model.* keys to fit; they start at the config's values
      loss: sigma_d                  # sigma_d (default) | sigma_q | error: mean x² over the run
      optimizer: adam                # adam (default) | sgd | rmsprop | adabelief (optax)
      steps: 150
      learning_rate: 0.05            # per step, in ln p when log is true
      log: true                      # optimise ln p (default), or p itself
      eps: 1.0e-2                    # adam's eps, on the normalised loss (see below)
      threshold: 0.1                 # identifiable if a 10 % error doubles the metric

What was chosen, and why:

- **Loss.** ``sigma_d`` is the mean of σ_d² over the cycles the summaries cover, i.e.
  ``sigma_d_rms²`` (exactly the per-cycle mean when ``simulation.t_skip`` is 0): it needs no
  traces. The optimiser sees the loss divided by its starting value, so its numbers are
  O(1) whatever the units; ``history`` holds the raw loss (rad², or the square of the
  plant's output unit for ``error``: m² for two_mass, (mg/dL)² for bergman).
- **Gradients** are forward mode (``jax.jacfwd``, one tangent per fitted key) through the
  scan, as in :mod:`fpijax.analysis._sensitivity`: the keys are few, and forward mode keeps no tape.
- **adam's eps.** adam divides each coordinate's step by that coordinate's own gradient
  scale, so a parameter whose gradient is a million times smaller would still take full
  steps, driven by noise. On the normalised loss, ``eps`` 1e-2 sets the scale below which a
  coordinate counts as flat: a parameter that changes the loss by less than 1 % of its
  starting value per unit ln p barely moves, which is what "insignificant" means here.
- **Identifiability** is judged at the fit from the loss's curvature along each key,
  H_ii = ∂²L/∂(ln p_i)², by central differences (step 0.01 in ln p) of the exact gradient.
  Away from its floor, σ_d_rms rises like √(L_fit + (δ·slope_i)²) with slope_i = √(H_ii/2)
  (rad per unit relative error), so the relative error that doubles the metric over its
  fitted floor is ``detectable_error`` = √(3·L_fit)/slope_i. A key is identifiable from
  this control situation when ``detectable_error`` ≤ ``threshold``.
- **Divergence.** A step whose closed loop diverges ends the fit at the last good point
  (its summaries would cover only the cycles before the divergence and flatter the loss).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._errors import ConfigError, refuse
from fpijax._jsonio import json_ready
from fpijax._precision import enable_x64
from fpijax._result import Result, draw
from fpijax._units import summary_unit
from fpijax.config._build import refuse_unknown_keys
from fpijax.config._config import Config
from fpijax.config._load import load_config, normalize_overrides
from fpijax.config._points import field_of
from fpijax.io._writers import writer

LOSSES = {"sigma_d": "sigma_d_rms", "sigma_q": "sigma_q_rms", "error": "error_rms"}
_LOSS_SYMBOL = {"sigma_d": "σ_d", "sigma_q": "σ_q", "error": "e0"}
OPTIMIZERS = ("adam", "sgd", "rmsprop", "adabelief")
FIELDS = ("params", "loss", "optimizer", "steps", "learning_rate", "log", "eps", "threshold")
DEFAULTS = {
    "loss": "sigma_d",
    "optimizer": "adam",
    "steps": 150,
    "learning_rate": 0.05,
    "log": True,
    "eps": 1.0e-2,
    "threshold": 0.1,
}
CURVATURE_STEP = 0.01  # in ln p


@dataclass(frozen=True)
class IdentifySpec:
    """The validated ``identify:`` section."""

    params: tuple[str, ...]
    loss: str = "sigma_d"
    optimizer: str = "adam"
    steps: int = 150
    learning_rate: float = 0.05
    log: bool = True
    eps: float = 1.0e-2
    threshold: float = 0.1

    @property
    def summary(self) -> str:
        return LOSSES[self.loss]

    def to_dict(self) -> dict:
        return {
            "params": list(self.params),
            "loss": self.loss,
            "optimizer": self.optimizer,
            "steps": self.steps,
            "learning_rate": self.learning_rate,
            "log": self.log,
            "eps": self.eps,
            "threshold": self.threshold,
        }


def squared_unit(unit: str, superscript: str = "²") -> str:
    """'m' → 'm²', 'mg/dL' → '(mg/dL)²', '' → ''."""
    if not unit:
        return ""
    simple = unit.isalnum()
    return f"{unit}{superscript}" if simple else f"({unit}){superscript}"


def loss_doc(loss: str, plant) -> str:
    """What a loss is, in the units of ``plant``: 'mean σ_d² (rad²)', 'mean e0² (m²)'."""
    unit = squared_unit(summary_unit(LOSSES[loss], plant))
    return f"mean {_LOSS_SYMBOL[loss]}²" + (f" ({unit})" if unit else "")



def _positive_number(key, value):
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not (math.isfinite(value) and value > 0)
    ):
        refuse(f"identify.{key}", value, "a number > 0")
    return float(value)


def parse_identify(config: Config) -> IdentifySpec:
    """The config's ``identify:`` section → :class:`IdentifySpec` (refused with ConfigError
    before any computation)."""
    raw = config.identify
    if not raw:
        raise ConfigError(
            "identify: the config has no identify section (or it is empty); "
            "allowed: a mapping such as {params: [model.m2], steps: 150}"
        )
    refuse_unknown_keys("identify", raw, FIELDS)
    keys = raw.get("params")
    if isinstance(keys, str):
        keys = [keys]
    if not isinstance(keys, list) or not keys:
        refuse(
            "identify.params", keys, "a non-empty list of model.* keys, e.g. [model.m2, model.k1]"
        )
    plant, model = config.plant_type, config.model_type
    owner = f"plant.type {plant.name!r}" if model is plant else f"model.type {model.name!r}"
    allowed = (
        f"model.* keys of {owner} ("
        + ", ".join(f"model.{f}" for f in model.model_params)
        + ")"
    )
    seen = []
    for key in keys:
        if not isinstance(key, str) or not key.startswith("model."):
            refuse("identify.params", key, allowed)
        name = key.split(".", 1)[1]
        if field_of(key, config) is None:
            if name in model.params and model.params[name].plant_only:
                raise ConfigError(
                    f"identify.params: got {key!r}; the approximate model form of "
                    f"{model.name} has no {name}: it exists in the exact plant only "
                    f"(plant.{name}); allowed: {allowed}"
                )
            refuse("identify.params", key, allowed)
        if key in seen:
            refuse("identify.params", keys, "each key once")
        seen.append(key)
    spec = dict(DEFAULTS)
    spec.update({k: v for k, v in raw.items() if k != "params"})
    if spec["loss"] not in LOSSES:
        refuse(
            "identify.loss", spec["loss"], ", ".join(f"{k} ({loss_doc(k, plant)})" for k in LOSSES)
        )
    if spec["optimizer"] not in OPTIMIZERS:
        refuse("identify.optimizer", spec["optimizer"], ", ".join(OPTIMIZERS) + " (optax)")
    steps = spec["steps"]
    if isinstance(steps, float) and steps.is_integer():
        steps = int(steps)
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= 100_000:
        refuse("identify.steps", spec["steps"], "an integer from 1 to 100000")
    for key in ("learning_rate", "eps", "threshold"):
        spec[key] = _positive_number(key, spec[key])
    if not isinstance(spec["log"], bool):
        refuse("identify.log", spec["log"], "true or false")
    out = IdentifySpec(
        params=tuple(seen),
        loss=spec["loss"],
        optimizer=spec["optimizer"],
        steps=steps,
        learning_rate=spec["learning_rate"],
        log=spec["log"],
        eps=spec["eps"],
        threshold=spec["threshold"],
    )
    if out.log:
        for key in out.params:
            if float(config.get(key)) <= 0:
                raise ConfigError(
                    f"identify.params: {key} starts at {config.get(key)!r}, which log-parameters "
                    f"cannot represent; allowed: a start value > 0 ({key}: ...), or log: false"
                )
    return out


def make_optimizer(spec: IdentifySpec):
    import optax

    if spec.optimizer == "sgd":
        return optax.sgd(spec.learning_rate)
    return getattr(optax, spec.optimizer)(spec.learning_rate, eps=spec.eps)


# ---------------------------------------------------------------------------------------
# The differentiable loss
# ---------------------------------------------------------------------------------------


@functools.cache
def loss_and_grad_fn(keys: tuple[str, ...], summary: str):
    """Jitted ``(values (K,), params, static) → (loss, ∂loss/∂values (K,), diverged)``
    (:func:`identify` compiles it ahead, to time the compile apart).

    loss = summary² (the mean square over the counted cycles), ``values`` absolute. Where
    the rms is exactly 0 its tangent is 0 (finalize's double ``where``), so is the gradient.
    """
    import jax

    from fpijax.analysis._sensitivity import summaries_at

    def f(values, params, static):
        vec, full = summaries_at(values, params, static, keys, (summary,))
        return vec[0] ** 2, (vec[0], full["diverged"])

    def vg(values, params, static):
        g, (rms, diverged) = jax.jacfwd(f, has_aux=True)(values, params, static)
        return rms**2, g, diverged

    return jax.jit(vg, static_argnames=("static",))


# ---------------------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------------------


@dataclass
class IdentifyResult(Result):
    """A finished fit. ``history`` holds one entry per step (and the final point):
    ``{"step": i, "loss": L_i, key: value_i, ...}``; ``true`` the plant's values (NaN for a
    model form's parameter that the plant lacks).

    The result protocol (:class:`fpijax._result.Result`): :meth:`table` (the same text as
    :meth:`report`), :meth:`to_dict`, :meth:`plot` and ``save(out, force=False)``, which
    writes identify.json and identify.png (:func:`write_identify`).
    """

    config: Config
    spec: IdentifySpec
    start: dict[str, float]
    final: dict[str, float]
    true: dict[str, float]
    history: list[dict[str, float]] = field(repr=False)
    slope: dict[str, float] = field(default_factory=dict)
    detectable_error: dict[str, float] = field(default_factory=dict)
    identifiable: dict[str, bool] = field(default_factory=dict)
    sensitivity: Any = field(default=None, repr=False)
    stopped: str | None = None
    timings: dict[str, float] = field(default_factory=dict, repr=False)

    @property
    def loss_start(self) -> float:
        return self.history[0]["loss"]

    @property
    def loss_final(self) -> float:
        return self.history[-1]["loss"]

    def relative_error(self, key: str) -> float:
        """(final − plant value) / plant value; NaN where the plant value is 0 or missing."""
        true = self.true[key]
        return (self.final[key] - true) / true if true else float("nan")

    def table(self) -> str:
        """The findings as text: :meth:`report`."""
        return self.report()

    def report(self) -> str:
        """The final estimates, their identifiability, and part 1's sensitivity ranking."""
        width = max(len(k) for k in self.final)
        lines = [
            f"loss ({loss_doc(self.spec.loss, self.config.plant_type)}): "
            f"{self.loss_start:.4e} at the start, {self.loss_final:.4e} after "
            f"{len(self.history) - 1} steps",
            f"  {'parameter':<{width}}  {'start':>10}  {'final':>10}  {'plant':>10}  "
            f"{'error':>9}  {'detectable':>10}  identifiable",
        ]
        for key in self.final:
            det = self.detectable_error.get(key, float("nan"))
            ok = self.identifiable.get(key)
            verdict = "yes" if ok else "no: not identifiable from this control situation"
            lines.append(
                f"  {key:<{width}}  {self.start[key]:>10.5g}  {self.final[key]:>10.5g}  "
                f"{self.true[key]:>10.5g}  {100 * self.relative_error(key):>+8.3f}%  "
                f"{_percent(det):>10}  {verdict}"
            )
        lines.append(
            f"  (detectable: the relative error in a key that doubles "
            f"{self.spec.summary} over its fitted value; identifiable if <= "
            f"{_percent(self.spec.threshold)})"
        )
        lines.append(
            "  (identifiable: fitting through the significance metric finds the value; "
            "whether the measured signals determine it at their noise is `fpijax "
            "identifiability`'s learnable, a different question)"
        )
        if self.stopped:
            lines.append(f"  stopped early: {self.stopped}")
        if self.sensitivity is not None:
            name = self.spec.summary
            fitted = {k.replace("model.", "plant.") for k in self.final}
            sens = self.sensitivity
            ratio = name in sens.d_ratio
            floors = ("floors of the model controlling itself" if self.config.model_type
                      is not self.config.plant_type else "exact-model floors")
            what = f"d({name}/floor)/d ln p, in {floors}" if ratio else f"d {name}/d ln p"
            lines.append(f"sensitivity ranking at the config's point ({what}; fpijax sensitivity):")
            ranking = sens.ranking(name)
            kw = max(12, *(len(k) for k, _ in ranking))
            for i, (key, value) in enumerate(ranking):
                mark = "  <- fitted" if key in fitted else ""
                step = f"  ({sens.step_text(key)})" if key in sens.absolute else ""
                lines.append(f"  {i + 1:>2}  {key:<{kw}} {value:>+12.4e}{step}{mark}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain data (NaN as None): the estimates, the history, the verdicts, the loss, the
        spec and the point; what identify.json holds."""
        out = {
            "final": self.final,
            "start": self.start,
            "history": self.history,
            "true": self.true,
            "relative_error": {k: self.relative_error(k) for k in self.final},
            "identifiable": self.identifiable,
            "detectable_error": self.detectable_error,
            "slope": self.slope,
            "loss": {
                "name": self.spec.loss,
                "summary": self.spec.summary,
                "start": self.loss_start,
                "final": self.loss_final,
            },
            "spec": self.spec.to_dict(),
            "stopped": self.stopped,
            "point": self.config.to_dict(),
            "timings": self.timings,
        }
        if self.sensitivity is not None:
            name = self.spec.summary
            out["sensitivity"] = {
                "summary": name,
                "ranking": [k for k, _ in self.sensitivity.ranking(name)],
                "reading": self.sensitivity.reading(name),
                "d_log": self.sensitivity.d_log[name],
            }
        return json_ready(out)

    def plot(self, ax=None):
        """Loss and estimates/plant against the step (two panels), or the estimates on
        ``ax`` (drawn by :func:`fpijax.plots.plot_identify`).

        **Arguments:**

        - `ax`: the axes of the estimates alone (None: both panels on a new Figure).

        **Returns:**

        ``ax``, or the Figure of both panels.
        """
        return draw(self, ax=ax)


@writer(IdentifyResult, "identify")
def write_identify(result: IdentifyResult):
    """The files of a fit (:meth:`IdentifyResult.save` writes them): identify.png
    (:meth:`IdentifyResult.plot`), then identify.json (:meth:`IdentifyResult.to_dict`)."""
    return {"identify.json": result.to_dict()}, lambda: {"identify": result.plot()}


def _percent(x) -> str:
    if x is None or not math.isfinite(x):
        return "inf"
    return f"{100 * x:.3g}%"


# ---------------------------------------------------------------------------------------
# The fit
# ---------------------------------------------------------------------------------------


def identify(
    config: str | Path | Mapping | Config | None = None,
    *,
    progress: bool = False,
    with_sensitivity: bool = True,
    **overrides,
) -> IdentifyResult:
    """Fit the ``identify.params`` model keys to the config's plant from the closed loop's
    significance metric (see the module docstring), by gradient descent (optax) through the
    simulation.

    **Arguments:**

    - `config`: a YAML path, a mapping or a :class:`~fpijax.Config` with an ``identify:``
      section; its ``plant`` is the truth, its ``model`` (of ``model.type``, if another
      form) the start.
    - `progress`: print each stage (compile, fit, curvature) with its time, on stderr.
    - `with_sensitivity`: also compute the sensitivity ranking at the config's point
      (:func:`fpijax.sensitivity`; its floor is that of the config's model) for the report.
    - `**overrides`: dotted keys as ``section__key=value``
      (``fpijax.identify("sweeps/identify.yaml", model__m2=1.5)``).

    **Returns:**

    An :class:`IdentifyResult` (``start``, ``final``, ``true``, ``history``,
    ``identifiable``, ``detectable_error``; ``report()``, ``plot()``, ``save(out)``).
    """
    cfg = load_config(config, normalize_overrides(overrides))
    from fpijax._doctor import diagnose

    diagnose(cfg)  # every declaration checked before tracing: a broken one is named, not traced
    spec = parse_identify(cfg)
    enable_x64()
    import jax
    import jax.numpy as jnp
    import optax

    from fpijax._params import from_config
    from fpijax.analysis._sensitivity import compiled, say
    from fpijax.batch._progress import Progress

    t0 = time.perf_counter()
    params, static = from_config(cfg)
    keys = spec.params
    opt = make_optimizer(spec)
    start = np.array([float(cfg.get(k)) for k in keys])
    say(
        progress,
        f"identify: compiling the gradient of {spec.summary}² along {len(keys)} keys "
        f"({cfg.n_cycles} cycles, forward mode)...",
        end=" ",
    )
    vg, compile_seconds = compiled(
        loss_and_grad_fn(keys, spec.summary),
        (keys, spec.summary),
        jnp.asarray(start),
        params,
        static=static,
    )
    say(progress, f"{compile_seconds:.1f} s" if compile_seconds else "compiled already")

    def to_values(x):
        return np.exp(x) if spec.log else x

    def evaluate(p):
        """(loss, ∂loss/∂p, diverged) at absolute values p."""
        loss, g, diverged = jax.block_until_ready(vg(jnp.asarray(p, dtype=float), params))
        return float(loss), np.asarray(g), bool(diverged)

    def gradient(g_abs, p):  # in the optimiser's coordinates
        return g_abs * p if spec.log else g_abs

    t1 = time.perf_counter()
    x = np.log(start) if spec.log else start.copy()
    loss, g, diverged = evaluate(start)
    g = gradient(g, start)
    first_seconds = time.perf_counter() - t1
    if diverged or not math.isfinite(loss):
        raise ConfigError(
            "identify: the closed loop diverges at the start point "
            f"({_pairs(keys, start)}); "
            "allowed: a start from which the controller tracks"
        )
    say(
        progress,
        f"identify: loss {loss:.4e} at the start ({first_seconds:.2f} s a gradient); "
        f"{spec.steps} {spec.optimizer} steps...",
    )
    t1 = time.perf_counter()
    scale = 1.0 / loss if loss > 0 else 1.0
    update = jax.jit(lambda g, s, x: opt.update(g, s, x))
    state = opt.init(jnp.asarray(x))
    history = [_entry(0, loss, keys, to_values(x))]
    stopped = None
    bar = Progress(spec.steps, "identify", unit="steps", enabled=progress, bar_unit="step")
    for step in range(1, spec.steps + 1):
        if not np.all(np.isfinite(g)):
            stopped = f"non-finite gradient at step {step - 1}"
            break
        upd, state = update(jnp.asarray(g * scale), state, jnp.asarray(x))
        x_new = np.asarray(optax.apply_updates(jnp.asarray(x), upd))
        if not spec.log and np.any(x_new <= 0):
            stopped = f"step {step} would make a parameter <= 0; lower the learning rate"
            break
        p_new = to_values(x_new)
        loss_new, g_new, diverged = evaluate(p_new)
        g_new = gradient(g_new, p_new)
        if diverged or not math.isfinite(loss_new):
            stopped = (
                f"the closed loop diverged at step {step} "
                f"({_pairs(keys, to_values(x_new))}); "
                "the fit ends at the last good point (lower the learning rate)"
            )
            break
        x, loss, g = x_new, loss_new, g_new
        history.append(_entry(step, loss, keys, to_values(x)))
        bar.set(step, f"loss {loss:.3e}")
    bar.close()
    fit_seconds = time.perf_counter() - t1
    say(progress, f"identify: fit {fit_seconds:.1f} s, loss {loss:.4e}")

    say(
        progress,
        f"identify: curvature along each key ({2 * len(keys)} gradients)...",
        end=" ",
    )
    t1 = time.perf_counter()
    slope, detectable, identifiable = _identifiability(evaluate, to_values(x), loss, spec)
    curvature_seconds = time.perf_counter() - t1
    say(progress, f"{curvature_seconds:.1f} s")
    final = dict(zip(keys, map(float, to_values(x)), strict=True))
    sens = None
    sensitivity_seconds = 0.0
    if with_sensitivity:
        from fpijax.analysis._sensitivity import sensitivity

        say(
            progress,
            "identify: the sensitivity ranking of every plant parameter at the config's "
            "point (fpijax sensitivity; its own compile)",
        )
        t1 = time.perf_counter()
        sens = sensitivity(cfg, summaries=(spec.summary,), progress=progress)
        sensitivity_seconds = time.perf_counter() - t1
    wall = time.perf_counter() - t0
    timings = {
        "compile_seconds": compile_seconds,
        "first_gradient_seconds": first_seconds,
        "fit_seconds": fit_seconds,
        "curvature_seconds": curvature_seconds,
        "sensitivity_seconds": sensitivity_seconds,
        "sensitivity_compile_seconds": sens.timings["compile_seconds"] if sens else 0.0,
        "wall_seconds": wall,
        "cycles": cfg.n_cycles,
    }
    say(progress, "identify: " + timing_line(timings))

    def by_key(values):
        return dict(zip(keys, values, strict=True))

    return IdentifyResult(
        config=cfg,
        spec=spec,
        start=by_key(map(float, start)),
        final=final,
        true={k: _plant_value(cfg, k) for k in keys},
        history=history,
        slope=by_key(slope),
        detectable_error=by_key(detectable),
        identifiable=by_key(identifiable),
        sensitivity=sens,
        stopped=stopped,
        timings=timings,
    )


def timing_line(t: Mapping[str, float]) -> str:
    """Where an identification's time went: 'done in 21.0 s: compile 5.3 s, ...'."""
    parts = [
        ("compile", t.get("compile_seconds", 0.0)),
        ("first gradient", t.get("first_gradient_seconds", 0.0)),
        ("fit", t.get("fit_seconds", 0.0)),
        ("curvature", t.get("curvature_seconds", 0.0)),
    ]
    text = ", ".join(f"{name} {seconds:.1f} s" for name, seconds in parts)
    if t.get("sensitivity_seconds"):
        text += (
            f", sensitivity ranking {t['sensitivity_seconds']:.1f} s (of which compile "
            f"{t.get('sensitivity_compile_seconds', 0.0):.1f} s)"
        )
    rest = t.get("wall_seconds", 0.0) - sum(s for _, s in parts) - t.get("sensitivity_seconds", 0)
    return f"done in {t.get('wall_seconds', 0.0):.1f} s: {text}; other {max(rest, 0.0):.1f} s"


def _pairs(keys, values) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in zip(keys, values, strict=True))


def _entry(step, loss, keys, values) -> dict:
    out = {"step": int(step), "loss": float(loss)}
    out.update({k: float(v) for k, v in zip(keys, values, strict=True)})
    return out


def _plant_value(cfg: Config, key: str) -> float:
    """The exact plant's value of a model key: model.X pairs with plant.X (NaN where a model
    form's X is no parameter of the plant)."""
    name = key.split(".", 1)[1]
    return float(cfg.get(f"plant.{name}")) if name in cfg.plant_type.params else float("nan")


def _identifiability(evaluate, p, loss, spec: IdentifySpec):
    """slope_i = √(H_ii/2), H_ii = ∂²loss/∂(ln p_i)² by central differences of the exact
    gradient; the relative error that doubles the metric; the verdict (module docstring).
    A key at p = 0 (possible with log: false) has no relative scale: its verdict is None."""
    slopes, detectable, verdict = [], [], []
    for i in range(len(p)):
        if p[i] <= 0:
            slopes.append(float("nan"))
            detectable.append(float("nan"))
            verdict.append(None)
            continue
        grads = []
        for sign in (1.0, -1.0):
            q = np.array(p, dtype=float)
            q[i] *= math.exp(sign * CURVATURE_STEP)
            _, g, _ = evaluate(q)
            grads.append(g[i] * q[i])  # ∂loss/∂ln p_i
        curvature = (grads[0] - grads[1]) / (2.0 * CURVATURE_STEP)
        s = math.sqrt(max(curvature, 0.0) / 2.0)
        d = math.sqrt(3.0 * max(loss, 0.0)) / s if s > 0 else float("inf")
        slopes.append(s)
        detectable.append(d)
        verdict.append(bool(d <= spec.threshold))
    return slopes, detectable, verdict
