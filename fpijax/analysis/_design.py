"""``fpijax design``: which nominal trajectory makes the chosen parameters learnable?

It chooses the nominal's parameters θ (``--vary nominal.KEY=LO:HI``, each in its range) of
the config's identifiability experiment (:mod:`fpijax.analysis._identifiability`) that
minimise the largest sd over the ``--for`` keys, taken from the pseudo-inverse of the full
FIM (the other studied parameters are estimated jointly); ``criterion='D'`` minimises
log det of the ``--for`` block of FIM⁻¹ instead.

What was chosen:

- **Noise** σ_z stays at the preset's values (the config as given): a larger excursion is not
  granted a larger noise.
- **The parameters estimated jointly** are the studied keys that have a measurable effect at
  the preset (a key without one would make every FIM singular).
- **Gradients** are forward over forward: ``jax.jacfwd`` over θ of the FIM, itself a
  ``jax.jacfwd`` over the plant's parameters through the whole loop. θ has a few components,
  so forward mode keeps no per-cycle tape at either level.
- **The box**: θ = lo + (hi − lo)·(1 + sin u)/2 with u unconstrained, which reaches both end
  points (an optimum on the bound, common here, is attained, not approached) and lets optax's
  Adam run on u.
- **Starts** (``design.starts``, default 8) run as one batch (``jax.vmap``): the first at the
  preset's θ (clipped into the box), the others spread over the box (stratified in each key,
  shuffled with ``design.seed``).
- **Constraints** as smooth penalties on the log-criterion: max |Q_i| ≤ ``force_limit`` per
  input component (default 2 × the preset floor run's; ``none`` lifts it), the tracking error
  below half the error limit (the loop stays far from divergence), the deformed response
  below 0.9 D (no overflow). The final check is exact: not diverged, no overflow, force within
  the limit; the design is the best feasible iterate of any start.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Mapping, Sequence

import numpy as np

from fpijax._errors import ConfigError
from fpijax._precision import enable_x64
from fpijax.analysis import _fisher
from fpijax.analysis._identifiability import experiment, parse_spec, signals
from fpijax.analysis._sensitivity import floor_config, set_values
from fpijax.config._config import Config

CRITERIA = ("sd", "D")
SETTINGS = ("starts", "steps", "learning_rate", "force_limit", "seed")
# force_limit "preset": 2 × the preset floor run's largest |Q_i| (FORCE_FACTOR).
DEFAULTS = {"starts": 8, "steps": 40, "learning_rate": 0.15, "force_limit": "preset",
            "seed": 0}
FORCE_FACTOR = 2.0
PENALTY = 100.0  # weight of the squared constraint violations against the log-criterion
ERROR_MARGIN = 0.5  # tracking error kept below this fraction of simulation.error_limit
OVERFLOW_MARGIN = 0.9  # |r_def| kept below this fraction of controller.D


def _refuse(key: str, value, allowed: str):
    raise ConfigError(f"{key}: got {value!r}; allowed: {allowed}")


def parse_vary(config: Config, vary: Mapping | Sequence) -> dict[str, tuple[float, float]]:
    """{nominal key: (lo, hi)} from a mapping or ``["nominal.amplitude=0.1:2", ...]``; each key
    a numeric key of the config's nominal kind (a user Nominal's own Params included), each
    range inside its declared range, lo < hi."""
    from fpijax.batch._grid import varied_key
    from fpijax.config._load import load_config

    if not isinstance(vary, Mapping):
        items = {}
        for item in vary or []:
            key, sep, text = str(item).partition("=")
            lo, colon, hi = text.partition(":")
            try:
                items[key] = (float(lo), float(hi))
            except ValueError:
                _refuse("--vary", item, "NOMINAL_KEY=LO:HI, e.g. nominal.amplitude=0.1:2")
            if not sep or not colon:
                _refuse("--vary", item, "NOMINAL_KEY=LO:HI, e.g. nominal.amplitude=0.1:2")
        vary = items
    if not vary:
        _refuse("--vary", [], "at least one NOMINAL_KEY=LO:HI")
    out = {}
    for key, span in vary.items():
        if not str(key).startswith("nominal."):
            _refuse("--vary", key, "keys of the nominal trajectory (nominal.*): "
                    + ", ".join(f"nominal.{k}" for k in config.nominal_kind.params))
        varied_key(key, config, "--vary", kinds=("float",))
        lo, hi = (float(v) for v in span)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            _refuse(f"--vary {key}", f"{lo}:{hi}", "LO < HI, both finite")
        for v in (lo, hi):
            load_config(config, {key: v})  # refused if outside the key's declared range
        out[key] = (lo, hi)
    return out


def parse_settings(config: Config, **given) -> dict:
    """The design settings: DEFAULTS, the config's ``design:`` section, then ``given``."""
    raw = dict(getattr(config, "design", None) or {})
    for k, v in raw.items():
        if k not in SETTINGS:
            raise ConfigError(f"design.{k}: unknown key (value {v!r}); allowed keys: "
                              + ", ".join(SETTINGS))
    settings = {**DEFAULTS, **raw, **{k: v for k, v in given.items() if v is not None}}
    if given.get("force_limit") is None and "force_limit" not in raw:
        settings["force_limit"] = "preset"
    for key, low in (("starts", 1), ("steps", 1)):
        v = settings[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            _refuse(f"design.{key}", v, f"an integer >= {low}")
    settings["force_limit"] = parse_force_limit(settings["force_limit"])
    lr = settings["learning_rate"]
    if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not lr > 0:
        _refuse("design.learning_rate", lr, "a number > 0 (step in the unconstrained u)")
    return settings


def parse_force_limit(value):
    """'preset' (the default), None (``none``: no limit) or a force > 0 (the input's unit);
    refused otherwise."""
    if value is None or (isinstance(value, str) and value.lower() == "none"):
        return None
    if value == "preset":
        return value
    try:
        limit = float(value)
    except (TypeError, ValueError):
        limit = math.nan
    if isinstance(value, bool) or not limit > 0 or not math.isfinite(limit):
        _refuse("design.force_limit", value, "a force > 0 in the input's unit, none, or "
                f"preset ({FORCE_FACTOR:g} × the preset floor run's largest |Q|, the default)")
    return limit


def force_limits(value, preset_force: np.ndarray) -> np.ndarray | None:
    """The force limit per input component (None: no limit) from :func:`parse_force_limit`'s
    value and the preset floor run's max |Q_i|."""
    value = parse_force_limit(value)
    if value is None:
        return None
    if value == "preset":
        return FORCE_FACTOR * preset_force
    return np.full_like(preset_force, value)


# ---------------------------------------------------------------------------------------
# The differentiable criterion
# ---------------------------------------------------------------------------------------


def box(u, lo, hi):
    """θ = lo + (hi − lo)·(1 + sin u)/2: every u maps into [lo, hi], both ends attained."""
    import jax.numpy as jnp

    return lo + (hi - lo) * 0.5 * (1.0 + jnp.sin(u))


def unbox(theta, lo, hi):
    """A u that :func:`box` maps to θ (θ clipped into the box)."""
    x = np.clip((np.asarray(theta) - lo) / (hi - lo), 0.0, 1.0)
    return np.arcsin(2.0 * x - 1.0)


def _experiment_at(theta, params, static, vary, what, base):
    """(FIM over the plant keys' ln p (unweighted by σ), summary, max |Q_i|, max |r_def|,
    max error) of the experiment at nominal values θ."""
    import jax
    import jax.numpy as jnp

    from fpijax._loop import closed_loop

    params = set_values(params, vary, theta)
    summary, tr = closed_loop(params, static, traces=True)
    force = jnp.reshape(tr["force"], (tr["force"].shape[0], -1))
    replay = tr["force"]

    def z(values):
        keys, comps, loop = what
        return signals(values, params, static, keys, comps, loop, replay)[0]

    S = jax.jacfwd(z)(base) * base[None, None, :]  # (cycles, C, K): ∂z/∂ln p
    r_def = jnp.reshape(tr["r_def"], (tr["r_def"].shape[0], -1))
    return S, summary, jnp.max(jnp.abs(force), axis=0), jnp.max(jnp.abs(r_def))


def criterion_parts(theta, params, static, vary, what, base, sigma, mask, weight, for_idx,
                    kind):
    """(the log-criterion, the penalty terms' inputs) at θ: log max sd over the --for keys,
    or log det of their block of FIM⁺."""
    import jax.numpy as jnp

    S, summary, qmax, rmax = _experiment_at(theta, params, static, vary, what, base)
    rows = S * (weight / sigma)[None, :, None] * mask[:, None, None]
    WS = jnp.reshape(rows, (-1, S.shape[2]))
    fim = WS.T @ WS
    inv = jnp.linalg.pinv(fim, rtol=_fisher.PINV_RTOL, hermitian=True)
    block = inv[jnp.ix_(for_idx, for_idx)]
    if kind == "D":
        value = jnp.linalg.slogdet(block)[1]
    else:
        value = 0.5 * jnp.max(jnp.log(jnp.diagonal(block)))
    return value, {"qmax": qmax, "rmax": rmax, "error": summary["error_max"],
                   "diverged": summary["diverged"], "overflow": summary["overflow"],
                   "sd": jnp.sqrt(jnp.diagonal(block))}


@functools.cache
def step_fn(vary: tuple, what: tuple, for_idx: tuple, kind: str, learning_rate: float):
    """Jitted one Adam step of every start: (u (S, V), opt state, lo, hi, …) → (u', state',
    log-criterion (S,), penalised objective (S,), info). ``what`` is (keys, components,
    loop) of the experiment."""
    import jax
    import jax.numpy as jnp
    import optax

    opt = optax.adam(learning_rate)

    def objective(u, lo, hi, params, static, base, sigma, mask, weight, qlimit, elimit, D):
        theta = box(u, lo, hi)
        value, info = criterion_parts(theta, params, static, vary, what, base, sigma, mask,
                                      weight, jnp.asarray(for_idx), kind)
        over = jnp.maximum(info["qmax"] / qlimit - 1.0, 0.0)
        err = jnp.maximum(info["error"] / (ERROR_MARGIN * elimit) - 1.0, 0.0)
        ovf = jnp.maximum(info["rmax"] / (OVERFLOW_MARGIN * D) - 1.0, 0.0)
        penalty = PENALTY * (jnp.sum(over**2) + err**2 + ovf**2)
        total = value + penalty
        return total, (value, info, theta)

    def one(u, lo, hi, params, static, base, sigma, mask, weight, qlimit, elimit, D):
        f = functools.partial(objective, lo=lo, hi=hi, params=params, static=static,
                              base=base, sigma=sigma, mask=mask, weight=weight,
                              qlimit=qlimit, elimit=elimit, D=D)
        grad, (total, (value, info, theta)) = jax.jacfwd(
            lambda v: (lambda out: (out[0], out))(f(v)), has_aux=True)(u)
        return grad, total, value, info, theta

    def step(u, state, lo, hi, params, base, sigma, mask, weight, qlimit, elimit, D, static):
        batched = jax.vmap(one, in_axes=(0, None, None, None, None, None, None, None, None,
                                         None, None, None))
        grad, total, value, info, theta = batched(u, lo, hi, params, static, base, sigma,
                                                  mask, weight, qlimit, elimit, D)
        # A start whose loop broke has no usable gradient: it stands still.
        grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
        updates, state = opt.update(grad, state, u)
        return optax.apply_updates(u, updates), state, total, value, info, theta

    return opt, jax.jit(step, static_argnames=("static",))


# ---------------------------------------------------------------------------------------
# The driver
# ---------------------------------------------------------------------------------------


def starting_points(preset: np.ndarray, lo: np.ndarray, hi: np.ndarray, starts: int,
                    seed: int) -> np.ndarray:
    """(starts, V) values of θ: the preset's (clipped into the box), then points stratified
    over the box in each key (a Latin hypercube, shuffled with ``seed``)."""
    rng = np.random.default_rng(seed)
    out = [np.clip(preset, lo, hi)]
    n = starts - 1
    if n:
        frac = np.stack([(rng.permutation(n) + 0.5) / n for _ in lo], axis=1)
        out.extend(lo + (hi - lo) * frac)
    return np.array(out)


def _check_for(for_keys, studied, effect) -> tuple[str, ...]:
    if isinstance(for_keys, str):
        for_keys = [for_keys]
    if not for_keys:
        _refuse("--for", [], "at least one plant.* key studied by the experiment: "
                + ", ".join(studied))
    for key in for_keys:
        if key not in studied:
            _refuse("--for", key, "plant.* keys studied by the experiment: " + ", ".join(studied))
        if not effect[key]:
            _refuse("--for", key, "a key with a measurable effect in this experiment "
                    "(this one has none at the preset: no nominal change near it can help)")
    if len(set(for_keys)) != len(for_keys):
        _refuse("--for", list(for_keys), "each key once")
    return tuple(for_keys)


def design(config, *, for_keys: Sequence[str], vary, criterion: str = "sd",
           force_limit=None, starts: int | None = None, steps: int | None = None,
           learning_rate: float | None = None, seed: int | None = None, progress=False,
           **overrides):
    """Choose the nominal's parameters that make the ``for_keys`` learnable.

    **Arguments:**

    - `config`: a YAML path, a mapping or a :class:`~fpijax.Config`: the preset experiment
      (its noise levels stay fixed; its ``identifiability:`` section sets what is measured).
    - `for_keys`: the plant.* keys to make learnable (studied by the experiment).
    - `vary`: ``{nominal key: (lo, hi)}`` or ``["nominal.amplitude=0.1:2", ...]``.
    - `criterion`: ``sd`` (minimise the largest sd of ``for_keys``) or ``D`` (minimise log det
      of their block of FIM⁻¹).
    - `force_limit`: max |Q_i| allowed, in the input's unit; default 2 × the preset floor
      run's; ``"none"`` lifts it.
    - `starts`, `steps`, `learning_rate`, `seed`: the optimiser's (defaults 8, 40, 0.15, 0;
      or the config's ``design:`` section).
    - `progress`: print a line per stage on stderr.
    - `**overrides`: dotted keys as ``section__key=value``.

    **Returns:**

    A :class:`~fpijax.DesignResult` (``chosen``, ``sd_before``, ``sd_after``, ``history``;
    ``table()``, ``plot()``, ``save(out)``).
    """
    enable_x64()
    import jax
    import jax.numpy as jnp

    from fpijax._params import from_config
    from fpijax.analysis._design_result import DesignResult, nominal_traces
    from fpijax.analysis._sensitivity import say
    from fpijax.config._load import load_config, normalize_overrides

    cfg = load_config(config, normalize_overrides(overrides))
    if criterion not in CRITERIA:
        _refuse("--criterion", criterion, "sd (the largest sd, default) or D (log det)")
    ranges = parse_vary(cfg, vary)
    settings = parse_settings(cfg, starts=starts, steps=steps, learning_rate=learning_rate,
                              seed=seed, force_limit=force_limit)
    spec = parse_spec(cfg)
    start_time = time.perf_counter()
    say(progress, "design: the preset's experiment...")
    ex = experiment(cfg, spec)
    if ex["status"] != "ok":
        raise ConfigError(f"design: the preset's floor run has status {ex['status']} (at t = "
                          f"{ex.get('t_diverged')}): there is no experiment to improve")
    before = _fisher.analyse(_fisher.weighted(ex["S"], ex["mask"], ex["sigma"], ex["weight"]),
                             spec.keys)
    for_keys = _check_for(for_keys, spec.keys, before["effect"])
    keys = tuple(k for k in spec.keys if before["effect"][k])
    spec = type(spec)(**{**spec.__dict__, "keys": keys})
    for_idx = tuple(keys.index(k) for k in for_keys)
    floor = floor_config(cfg)
    params, static = from_config(floor)
    preset_q = _preset_force(floor)
    limits = force_limits(settings["force_limit"], preset_q)
    vkeys = tuple(ranges)
    lo = np.array([ranges[k][0] for k in vkeys])
    hi = np.array([ranges[k][1] for k in vkeys])
    theta0 = starting_points(np.array([float(cfg.get(k)) for k in vkeys]), lo, hi,
                             settings["starts"], settings["seed"])
    u = jnp.asarray(unbox(theta0, lo, hi))
    what = (spec.keys, spec.components, spec.loop)  # hashable: the program's key
    opt, step = step_fn(vkeys, what, for_idx, criterion, float(settings["learning_rate"]))
    state = opt.init(u)
    base = jnp.asarray([float(floor.get(k)) for k in keys])
    args = (jnp.asarray(lo), jnp.asarray(hi), params, base, jnp.asarray(ex["sigma"]),
            jnp.asarray(ex["mask"], dtype=float), float(ex["weight"]),
            jnp.asarray(limits if limits is not None else np.full_like(preset_q, np.inf)),
            float(floor.simulation["error_limit"]), float(floor.controller["D"]))
    say(progress, f"design: compiling the second-order program ({settings['starts']} starts, "
        f"{len(keys)} parameters, {floor.n_cycles} cycles)...", end=" ")
    t0 = time.perf_counter()
    program = step.lower(u, state, *args, static=static).compile()
    compile_seconds = time.perf_counter() - t0
    say(progress, f"{compile_seconds:.1f} s")
    history = []
    t0 = time.perf_counter()
    for it in range(settings["steps"] + 1):
        new_u, new_state, total, value, info, theta = jax.block_until_ready(
            program(u, state, *args))
        history.append(_record(value, total, info, theta, limits))
        u, state = new_u, new_state
        if progress and it % 10 == 0:
            rec = history[-1]
            best = (f"{rec['value'][rec['feasible']].min():.4g}" if rec["feasible"].any()
                    else "none feasible")
            say(True, f"design: iteration {it}: best log-criterion {best}")
    polish = _polish(program, state, args, history, lo, hi, limits)
    run_seconds = time.perf_counter() - t0
    best = _best(history + polish, criterion)
    sd_after = dict(zip(for_keys, best["sd"], strict=True)) if best else {}
    chosen = dict(zip(vkeys, best["theta"], strict=True)) if best else {}
    designed = load_config(cfg, chosen) if chosen else None
    traces = nominal_traces(floor, load_config(floor, chosen) if chosen else None)
    return DesignResult(
        config=cfg, designed=designed, for_keys=for_keys, ranges=ranges, criterion=criterion,
        force_limit=None if limits is None else limits.tolist(),
        preset_force=preset_q.tolist(), settings=settings, chosen=chosen,
        criterion_before=_criterion_value(before, for_keys, criterion),
        criterion_after=best["criterion"] if best else math.nan,
        sd_before={k: before["sd"][k] for k in for_keys}, sd_after=sd_after,
        history=history, traces=traces,
        timings={"compile_seconds": compile_seconds, "run_seconds": run_seconds,
                 "iterations": settings["steps"] + 1,
                 "wall_seconds": time.perf_counter() - start_time})


def _preset_force(floor: Config) -> np.ndarray:
    """max_k |Q_k,i| per input component of the preset's floor run."""
    from fpijax.analysis._identifiability import floor_run

    force = floor_run(floor)[1]["force"]
    return np.nanmax(np.abs(np.reshape(force, (force.shape[0], -1))), axis=0)


def _criterion_value(analysis: dict, for_keys, criterion: str) -> float:
    """The criterion (largest sd, or det of the FIM⁻¹ block as log det) from an analysis."""
    if criterion == "sd":
        return max(analysis["sd"][k] for k in for_keys)
    keys = list(analysis["sd"])
    keep = [j for j, k in enumerate(keys) if analysis["effect"][k]]
    fim = analysis["fim"][np.ix_(keep, keep)]
    inv = np.linalg.pinv(fim, rcond=_fisher.PINV_RTOL, hermitian=True)
    idx = [keep.index(keys.index(k)) for k in for_keys]
    return float(np.linalg.slogdet(inv[np.ix_(idx, idx)])[1])


def _polish(program, state, args, history, lo, hi, limits, rounds: int = 2) -> list[dict]:
    """Where the best iterate is infeasible (a penalty lets the optimum sit just past a
    binding constraint), search the segment from the best feasible iterate to it: one batch
    of as many points as there are starts per round (the same compiled program), then the
    sub-segment around the last feasible one. Returns the records of those evaluations."""
    import jax.numpy as jnp

    flat = [(r["value"][s], r["feasible"][s], r["theta"][s])
            for r in history for s in range(r["value"].shape[0]) if np.isfinite(r["value"][s])]
    feasible = [f for f in flat if f[1]]
    if not flat or not feasible:
        return []
    best_any = min(flat, key=lambda f: f[0])
    if best_any[1]:
        return []
    a, b = np.asarray(min(feasible, key=lambda f: f[0])[2]), np.asarray(best_any[2])
    n = history[0]["value"].shape[0]
    out = []
    for _ in range(rounds):
        frac = np.linspace(0.0, 1.0, n)
        theta = a[None, :] + frac[:, None] * (b - a)[None, :]
        u = jnp.asarray(unbox(theta, lo, hi))
        _, _, total, value, info, th = program(u, state, *args)
        rec = _record(value, total, info, th, limits)
        out.append(rec)
        ok = np.flatnonzero(rec["feasible"])
        if ok.size == 0:
            break
        last = ok.max()
        if last == n - 1:
            break
        a, b = theta[last], theta[last + 1]
    return out


def _record(value, total, info, theta, limits) -> dict:
    """One iteration of every start, as NumPy, with the exact feasibility check."""
    value, total = np.asarray(value), np.asarray(total)
    qmax = np.asarray(info["qmax"])
    ok = ~np.asarray(info["diverged"]) & (np.asarray(info["overflow"]) == 0)
    ok &= np.isfinite(value)
    if limits is not None:
        ok &= (qmax <= np.asarray(limits) * (1 + 1e-9)).all(axis=1)
    return {"value": value, "objective": total, "theta": np.asarray(theta), "feasible": ok,
            "sd": np.asarray(info["sd"]), "qmax": qmax}


def _best(history, criterion: str) -> dict | None:
    """The best feasible iterate of any start: θ, its sd of the --for keys, criterion."""
    best = None
    for rec in history:
        for s in range(rec["value"].shape[0]):
            if rec["feasible"][s] and (best is None or rec["value"][s] < best["value"]):
                best = {"value": float(rec["value"][s]), "theta": rec["theta"][s].tolist(),
                        "sd": rec["sd"][s].tolist()}
    if best is None:
        return None
    # The log-criterion back in the criterion's own terms: the largest sd, or log det.
    best["criterion"] = math.exp(best["value"]) if criterion == "sd" else best["value"]
    return best
