"""``fpijax.analysis._identifiability``: can this experiment learn the parameters?

The experiment is the config's exact-model floor run (the plant at the model's values, the
model controlling it; for a model form, the model's own type controlling itself), over its
summarised cycles (t_n ≥ t_skip). For every studied parameter p_j of that plant:

    S[k, z, j] = ∂z_k/∂ln p_j

for each measured signal component z (``measure``: the output ``y``, the input ``Q``, a
plant state or output by name) at cycle k, by ``jax.jacfwd`` through the whole
``lax.scan`` of :func:`fpijax._loop.closed_loop` (one tangent per parameter, one compiled
program). Two experiments:

- ``loop: closed`` (default): the plant's p_j moves, the model and the controller stay; the
  controller sees the full plant state, so Q carries what the state feedback saw.
- ``loop: open``: the floor run's recorded input is replayed on the plant with p_j moved, no
  controller. Q is then no measurement (refused in ``measure``).

Either way the initial state follows the plant's own rule at the moved parameters, and a
nominal that depends on a plant parameter (two_mass's l2 offsets q2N) moves with it: that
dependence is part of the experiment.

Noise σ_z (``noise``, default 1 % of max_k |z_k| over the floor run), samples every
``sample_interval`` Δ (default t_end/1000): each cycle weighs τ/Δ, so the FIM does not depend
on the control cycle. :mod:`fpijax.analysis._fisher` reads the FIM (sd, δ, γ, the invisible
directions); ``learnable`` means sd ≤ 0.1 (10 %).

Parameters studied by default: every ``plant.*`` key of the floor's plant type whose model
value is non-zero (ln p needs p ≠ 0); plant-only keys (no model value) and zero-valued keys
are listed as not studied.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fpijax._errors import ConfigError
from fpijax._precision import enable_x64
from fpijax.analysis._sensitivity import compiled, floor_config
from fpijax.config._config import Config

LOOPS = ("closed", "open")
DEFAULT_NOISE = 0.01  # σ_z: 1 % of the component's largest magnitude over the floor run
DEFAULT_SAMPLES = 1000  # Δ = t_end / 1000
SETTINGS = ("keys", "measure", "noise", "loop", "sample_interval")


@dataclass(frozen=True)
class Spec:
    """What to study and how it is measured (validated).

    ``keys`` the plant.* keys studied; ``not_studied`` {key: why}; ``measure`` the signal
    names; ``components`` (label, source, index) per measured component; ``noise``
    {signal: σ in its unit} where given; ``loop``; ``sample_interval`` Δ (time unit)."""

    keys: tuple[str, ...]
    not_studied: dict
    measure: tuple[str, ...]
    components: tuple
    noise: dict
    loop: str
    sample_interval: float
    # Components that may be identically 0 (signals added only to suggest a measurement):
    # they get σ = ∞ there instead of a refusal.
    optional: tuple = ()


def _refuse(key: str, value, allowed: str):
    raise ConfigError(f"identifiability.{key}: got {value!r}; allowed: {allowed}")


def default_keys(floor: Config) -> tuple[tuple[str, ...], dict]:
    """(the studied plant.* keys, {key: why not} for the others) of a floor config."""
    plant, keys, skipped = floor.plant_type, [], {}
    for name, param in plant.params.items():
        key = f"plant.{name}"
        if param.plant_only:
            skipped[key] = "exact plant only (the model has no value for it)"
        elif float(floor.model[name]) == 0.0:
            skipped[key] = "its value is 0 (ln p is undefined)"
        else:
            keys.append(key)
    return tuple(keys), skipped


def _components(plant, measure: Sequence[str], loop: str) -> tuple:
    """(label, source, index) per measured component: source 'y', 'Q' or a state name."""
    out = []
    m = plant.inputs
    for name in measure:
        if name == "Q" and loop == "open":
            _refuse("measure", list(measure), "signals of the open-loop replay: y, an output "
                    "or a state name (Q is the replayed input, not a measurement)")
        if name in ("y", "Q"):
            labels = plant.outputs if name == "y" else (
                ("Q",) if m == 1 else tuple(f"Q[{i}]" for i in range(m)))
            out += [(lab if name == "y" else lab, name, i) for i, lab in enumerate(labels)]
        elif name in plant.outputs and name not in plant.states:
            out.append((name, "y", plant.outputs.index(name)))
        elif name in plant.states:
            out.append((name, name, 0))
        else:
            allowed = ["y", *(["Q"] if loop == "closed" else []), *plant.states,
                       *[o for o in plant.outputs if o not in plant.states]]
            _refuse("measure", name, "a list of " + ", ".join(allowed))
    labels = [c[0] for c in out]
    if len(set(labels)) != len(labels):
        _refuse("measure", list(measure), "each signal once (y is the output "
                + ", ".join(plant.outputs) + ")")
    return tuple(out)


def parse_spec(config: Config, **given) -> Spec:
    """The identifiability settings: the config's ``identifiability:`` section (if its
    schema carries one) with the keyword arguments on top; refused (ConfigError, naming the
    key) before anything is computed."""
    raw = dict(getattr(config, "identifiability", None) or {})
    for k, v in raw.items():
        if k not in SETTINGS:
            raise ConfigError(f"identifiability.{k}: unknown key (value {v!r}); allowed keys: "
                              + ", ".join(SETTINGS))
    raw.update({k: v for k, v in given.items() if v is not None})
    floor = floor_config(config)
    plant = floor.plant_type
    loop = raw.get("loop", "closed")
    if loop not in LOOPS:
        _refuse("loop", loop, "closed or open")
    measure = raw.get("measure", ["y", "Q"] if loop == "closed" else ["y"])
    if isinstance(measure, str):
        measure = [measure]
    if not isinstance(measure, Sequence) or not measure:
        _refuse("measure", measure, "a non-empty list of signals such as [y, Q]")
    comps = _components(plant, list(measure), loop)
    studied, skipped = default_keys(floor)
    keys = raw.get("keys")
    if keys is None:
        keys = studied
    else:
        keys = [keys] if isinstance(keys, str) else list(keys)
        for key in keys:
            if key not in studied:
                why = skipped.get(key, "not a plant parameter of " + plant.name)
                _refuse("keys", key, "plant.* keys of " + plant.name + " with a model value "
                        f"other than 0 ({', '.join(studied)}); {key}: {why}")
        if len(set(keys)) != len(keys) or not keys:
            _refuse("keys", keys, "a non-empty list, each key once")
        skipped = {**skipped, **{k: "not asked for" for k in studied if k not in keys}}
    noise = raw.get("noise")
    noise = _parse_noise(noise, list(measure))
    t_end = float(config.simulation["t_end"])
    delta = raw.get("sample_interval", t_end / DEFAULT_SAMPLES)
    if isinstance(delta, bool) or not isinstance(delta, (int, float)) or not delta > 0 \
            or not math.isfinite(delta):
        _refuse("sample_interval", delta, f"a time > 0 in {plant.unit('t') or 'time units'}")
    return Spec(tuple(keys), skipped, tuple(measure), comps, noise, loop, float(delta))


def _parse_noise(noise, measure: list[str]) -> dict:
    """{signal: σ} from a mapping, or a number when one signal is measured."""
    if noise is None:
        return {}
    if isinstance(noise, (int, float)) and not isinstance(noise, bool):
        if len(measure) != 1:
            _refuse("noise", noise, "a mapping {signal: sigma in its unit} when several "
                    "signals are measured, e.g. {y: 1.0e-4, Q: 0.05}")
        noise = {measure[0]: noise}
    if not isinstance(noise, Mapping):
        _refuse("noise", noise, "a mapping {signal: sigma in its unit}")
    out = {}
    for k, v in noise.items():
        if k not in measure:
            _refuse("noise", dict(noise), "keys among the measured signals " + ", ".join(measure))
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 \
                or not math.isfinite(v):
            _refuse(f"noise.{k}", v, "a number > 0 in the signal's unit")
        out[k] = float(v)
    return out


# ---------------------------------------------------------------------------------------
# The differentiable core
# ---------------------------------------------------------------------------------------


def _pick(states, force, y, comps):
    """(cycles, C) stack of the measured components."""
    import jax.numpy as jnp

    cols = []
    for _, source, i in comps:
        sig = y if source == "y" else force if source == "Q" else states[source]
        cols.append(sig if jnp.ndim(sig) == 1 else sig[:, i])
    return jnp.stack(cols, axis=1)


def _outputs(plant, states: dict, p):
    """y along the run from the state traces: (cycles,) or (cycles, m)."""
    import jax

    s = tuple(states[name] for name in plant.states)
    return jax.vmap(lambda *x: plant.output(tuple(x), p))(*s)


def signals(values, params, static, keys: tuple, comps: tuple, loop: str, replay):
    """(cycles, C) measured signals with ``keys`` set to ``values`` (absolute).

    **Arguments:**

    - `values`: (K,) the studied parameters' values (their unit), maybe traced.
    - `params`, `static`: the floor run's :func:`fpijax._params.from_config`.
    - `keys`, `comps`, `loop`: as in :class:`Spec`.
    - `replay`: the floor's recorded input, (cycles,) or (cycles, m), for ``loop='open'``.

    **Returns:**

    (the signals (cycles, C), one column per component in its unit; the closed loop's
    summary dict, or None for the replay).
    """
    import jax
    import jax.numpy as jnp

    from fpijax._loop import closed_loop, initial_state
    from fpijax._rk4 import rk4
    from fpijax.analysis._sensitivity import set_values

    params = set_values(params, keys, values)
    plant = static.plant
    if loop == "closed":
        summary, tr = closed_loop(params, static, traces=True)
        states = {name: tr[name] for name in plant.states}
        return _pick(states, tr["force"], _outputs(plant, states, params.plant), comps), summary
    # The initial-state rule at the moved parameters, from the nominal at t = 0 (whose
    # offset may depend on a plant parameter, as two_mass's l2).
    kind = static.nominal
    offset = kind.plant_offset(plant, params.plant)
    nominal0 = kind.chain(kind.init(params.nominal), jnp.zeros((), params.simulation.dt.dtype),
                          params.nominal, plant.order, offset)
    if plant.inputs > 1:
        nominal0 = tuple(jnp.broadcast_to(v, (plant.inputs,)) for v in nominal0)
    s0 = initial_state(params, static, nominal0)
    field_ = plant.vector_field

    def step(s, u):
        nxt = rk4(lambda x: field_(x, u, params.plant), s, params.simulation.dt,
                  static.substeps)
        return tuple(nxt), s

    _, st = jax.lax.scan(step, tuple(s0), replay)
    states = dict(zip(plant.states, st, strict=True))
    return _pick(states, replay, _outputs(plant, states, params.plant), comps), None


@functools.cache
def sensitivity_fn(keys: tuple, comps: tuple, loop: str):
    """Jitted ``(values, params, replay, static) → (∂Z/∂values (cycles, C, K), (Z, summary))``
    (:func:`signals`)."""
    import jax

    def jac(values, params, replay, static):
        f = functools.partial(signals, params=params, static=static, keys=keys, comps=comps,
                              loop=loop, replay=replay)
        return jax.jacfwd(lambda v: (lambda z: (z[0], z))(f(v)), has_aux=True)(values)

    return jax.jit(jac, static_argnames=("static",))


def floor_run(floor: Config):
    """(summary, traces) of the floor run, as NumPy."""
    from fpijax._loop import closed_loop_jit
    from fpijax._params import from_config

    params, static = from_config(floor)
    summary, tr = closed_loop_jit(params, static, traces=True)
    return ({k: np.asarray(v) for k, v in summary.items()},
            {k: np.asarray(v) for k, v in tr.items()})


def noise_levels(spec: Spec, Z: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """σ_z per component: the given one, else DEFAULT_NOISE × max |z| over the counted cycles.
    A signal identically 0 there has no default: refused, naming it."""
    out = []
    for c, (label, source, _) in enumerate(spec.components):
        name = next(n for n in spec.measure if n == source or n == label or
                    (n == "y" and source == "y"))
        if name in spec.noise:
            out.append(spec.noise[name])
            continue
        top = float(np.max(np.abs(Z[mask, c]))) if mask.any() else 0.0
        if not top > 0 and label in spec.optional:
            out.append(math.inf)
            continue
        if not top > 0:
            _refuse("noise", None, f"a number for {label}: it is 0 over the whole run, so "
                    "1 % of its largest magnitude is no noise level")
        out.append(DEFAULT_NOISE * top)
    return np.array(out)


def experiment(config: Config, spec: Spec) -> dict:
    """The sensitivities of the experiment and everything the FIM needs.

    **Returns:**

    A dict: ``floor`` (its Config), ``summary`` (the floor run's), ``status`` ('ok',
    'diverged' or 'replay-diverged'), ``t`` (cycles,), ``Z`` (cycles, C) and ``S``
    (cycles, C, K: ∂z/∂ln p), ``mask`` the counted cycles, ``sigma`` (C,), ``weight``
    √(τ/Δ), ``timings``.
    """
    enable_x64()
    import jax
    import jax.numpy as jnp

    from fpijax._params import from_config

    floor = floor_config(config)
    start = time.perf_counter()
    params, static = from_config(floor)
    n = floor.n_cycles
    t = np.arange(n) * float(floor.simulation["dt"])
    out = {"floor": floor, "t": t, "status": "ok"}
    tr = floor_summary = None
    if spec.loop == "open":  # the floor run's input, to replay
        floor_summary, tr = floor_run(floor)
        if bool(floor_summary["diverged"]):
            out.update(status="diverged", t_diverged=float(floor_summary["t_diverged"]))
            return out
        replay = jnp.asarray(tr["force"])
    else:  # not read: the closed loop makes its own input
        m = floor.plant_type.inputs
        replay = jnp.zeros((n,) if m == 1 else (n, m))
    base = np.array([float(floor.get(k)) for k in spec.keys])
    fn = sensitivity_fn(spec.keys, spec.components, spec.loop)
    compile_start = time.perf_counter()
    program, compile_seconds = compiled(fn, (spec.keys, spec.components, spec.loop),
                                        jnp.asarray(base), params, replay, static=static)
    run_start = time.perf_counter()
    J, (Z, summary) = jax.block_until_ready(program(jnp.asarray(base), params, replay))
    run_seconds = time.perf_counter() - run_start
    if summary is not None and bool(summary["diverged"]):
        out.update(status="diverged", t_diverged=float(summary["t_diverged"]))
        return out
    J, Z = np.asarray(J), np.asarray(Z)
    out["summary"] = {k: np.asarray(v) for k, v in (summary or floor_summary).items()}
    mask = (t >= float(floor.simulation["t_skip"])) & np.isfinite(Z).all(axis=1)
    if spec.loop == "open":
        bad = ~np.isfinite(Z).all(axis=1)
        ny = [c for c, comp in enumerate(spec.components) if comp[1] == "y"]
        limit = float(floor.simulation["error_limit"])
        nominal = np.stack([tr[f"{o}_nominal"] for o in floor.plant_type.outputs], axis=1)
        y = Z[:, ny] if len(ny) == nominal.shape[1] else nominal
        bad |= np.abs(y - nominal).max(axis=1) > limit
        if bad.any():
            out.update(status="replay-diverged", t_diverged=float(t[np.argmax(bad)]))
            return out
    sigma = noise_levels(spec, Z, mask)
    tau = float(floor.simulation["dt"])
    out.update(Z=Z, S=J * base, mask=mask, sigma=sigma,
               weight=math.sqrt(tau / spec.sample_interval),
               timings={"floor_seconds": compile_start - start,
                        "compile_seconds": compile_seconds, "run_seconds": run_seconds})
    return out


def identifiability(
    config: str | Path | Mapping | Config | None = None,
    *,
    keys: Sequence[str] | None = None,
    measure: Sequence[str] | None = None,
    noise: float | Mapping | None = None,
    loop: str | None = None,
    sample_interval: float | None = None,
    **overrides,
):
    """Can the config's experiment learn its plant parameters? The Fisher information of
    the exact-model floor run's measured signals, by forward-mode autodiff through the loop.

    **Arguments:**

    - `config`: a YAML path, a mapping or a :class:`~fpijax.Config` (None: the defaults).
    - `keys`: the plant.* keys to study (default: every one whose model value is not 0).
    - `measure`: the measured signals: ``y`` (every output), ``Q`` (every input, closed
      loop only), a state or output by name (default ``[y, Q]`` closed, ``[y]`` open).
    - `noise`: σ per signal in its unit, ``{signal: σ}`` (or one number when one signal is
      measured); default 1 % of each component's largest magnitude over the run.
    - `loop`: ``closed`` (default: the controller runs) or ``open`` (the floor run's
      recorded input replayed on the plant, no controller).
    - `sample_interval`: Δ, the time between samples the noise refers to (default
      t_end/1000); each control cycle weighs τ/Δ.
    - `**overrides`: dotted keys as ``section__key=value``, as in :func:`fpijax.run`.

    The config's ``identifiability:`` section, where its schema has one, gives the same
    settings; the arguments win.

    **Returns:**

    An :class:`~fpijax.IdentifiabilityResult` (``sd``, ``delta``, ``gamma``, ``pairs``,
    ``invisible``, ``learnable``; ``table()``, ``plot()``, ``save(out)``).
    """
    from fpijax.analysis._identifiability_result import build_result  # the result's module
    from fpijax.config._load import load_config, normalize_overrides

    cfg = load_config(config, normalize_overrides(overrides))
    from fpijax._doctor import diagnose

    # every declaration checked before tracing (a broken one is named, not traced); a floor
    # that cannot start is reported with the result, not raised
    diagnose(cfg, exact="report")
    spec = parse_spec(cfg, keys=keys, measure=measure, noise=noise, loop=loop,
                      sample_interval=sample_interval)
    start = time.perf_counter()
    ex = experiment(cfg, spec)
    result = build_result(cfg, spec, ex)
    result.timings = {**result.timings, "wall_seconds": time.perf_counter() - start}
    return result
