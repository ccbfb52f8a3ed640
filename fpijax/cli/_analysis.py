"""The analysis subcommands of ``fpijax``: ``rank``, ``sensitivity``, ``identify`` and
``gsa``.

:func:`register` adds them to the main parser's subparsers (:func:`fpijax.cli.main` runs
them); each handler returns an exit code. Configs are validated (including their
``identify:``/``gsa:`` sections) and the result directory is checked before anything is
computed, and a line says what is being computed before the long work starts. JAX is
imported only inside the handlers, so ``fpijax --help`` stays fast. ConfigError and
ResultsError propagate to the main CLI, which prints them and exits 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fpijax.cli._args import add_config_arguments, add_max_hours_argument, use_agg
from fpijax.config._load import load_config, parse_set

# The shipped config each command's help names as its example.
EXAMPLES = {
    "rank": "sweeps/exact.yaml",
    "sensitivity": "sweeps/exact.yaml",
    "identify": "sweeps/identify.yaml",
    "gsa": "sweeps/gsa.yaml",
    "identifiability": "sweeps/exact.yaml",
    "design": "sweeps/duffing.yaml",
}


def _common(p: argparse.ArgumentParser, command: str) -> None:
    add_config_arguments(p, example=EXAMPLES[command])
    p.add_argument(
        "--out", type=Path, help=f"result directory (default: results/<name>-{command}/)"
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing result")
    add_max_hours_argument(p)


def register(subparsers) -> None:
    """Add the ``rank``, ``sensitivity``, ``identify`` and ``gsa`` subcommands."""
    p = subparsers.add_parser(
        "rank",
        help="which parameters must I identify precisely? a ranked table for the config's plant",
        description="For every model parameter of the config's plant type, one at a time, "
        "put the exact plant 10 % and 50 % off the model's value (each way) and run all "
        "points, adaptive and not, in one batched call. Prints the parameters ranked in "
        "bands decided by the elasticity of the response mismatch (E10 >= 1: identify "
        "precisely; E50 < 0.1: can stay rough; free of D, first-order convergent in dt: "
        "a row within 15 % of a threshold is marked borderline, and --convergence settles "
        "it), beside the significance "
        "ratio (sigma_d over the exact-model floor), with each step's status (measured, "
        "skipped, cannot start, diverged, overflowed, floor-diverged), and writes "
        "rank.json, rank.csv and rank.png. --form adds a model form's row beside the "
        "parameters.",
    )
    _common(p, "rank")
    p.add_argument(
        "--form",
        dest="forms",
        action="append",
        default=[],
        metavar="NAME",
        help="also rank the model form NAME (a plant type used as model.type, e.g. "
        "arm2_no_coriolis for arm2) beside the parameters; its E is its excess over the form "
        "controlling itself (repeatable)",
    )
    p.add_argument(
        "--convergence",
        action="store_true",
        help="also run every step and the floor at dt/2 and read the bands on E's limit in "
        "dt, E∞ = 2·E(dt/2) − E(dt), with |E(dt/2) − E(dt)| as its error bar; a row is "
        "borderline when its threshold lies inside E∞ ± bar. Cost, measured in one call on "
        "a 2-core AVX2 EPYC: 1.6x (duffing preset) and 1.8x (bergman) the wall time of a "
        "plain rank, where compiling dominates; the simulations alone take 2.4x and 3.1x "
        "(the dt/2 runs have twice the cycles). The closing line prints the ratio of your "
        "run",
    )
    p.add_argument(
        "--format",
        choices=("text", "markdown", "latex", "csv"),
        default="text",
        help="how the table is printed: text (default), markdown, latex (a booktabs table "
        "for a paper) or csv; every mark is footnoted in each. Other than text, stdout "
        "holds the table alone (the progress lines go to stderr), so it can be redirected "
        "into a file",
    )
    p.add_argument(
        "--identifiability",
        action="store_true",
        help="also say whether the exact-model experiment can learn each parameter from "
        "its measured output and input at 1 %% noise (sd, worst partner gamma, learnable, "
        "one sentence per row; settings from the config's identifiability: section)",
    )
    p.set_defaults(handler=cmd_rank)

    p = subparsers.add_parser(
        "sensitivity",
        help="local sensitivities d summary / d ln p of every plant parameter (autodiff)",
        description="Forward-mode derivatives of sigma_d_rms, sigma_q_rms and error_rms with "
        "respect to ln p for every plant.* parameter of the config's plant type, at the "
        "config's point. Writes sensitivity.json and a tornado chart, and prints the ranked "
        "table.",
    )
    _common(p, "sensitivity")
    p.set_defaults(handler=cmd_sensitivity)

    p = subparsers.add_parser(
        "identify",
        help="fit model parameters to the plant from the significance metric (optax)",
        description="Fit the identify: section's model.* keys to the config's plant by "
        "gradient descent on the closed loop's mean sigma_d^2. Writes identify.json and the "
        "fit curves, and prints the estimates with their identifiability.",
    )
    _common(p, "identify")
    p.set_defaults(handler=cmd_identify)

    p = subparsers.add_parser(
        "gsa",
        help="global (Sobol or Morris) sensitivity over the gsa: ranges (needs SALib)",
        description="Sample the gsa: section's parameter ranges, run every sample in vmapped "
        "chunks and compute Sobol (or Morris) indices with confidence intervals. Writes "
        'gsa.json, gsa.png and samples.npz. Needs SALib: pip install "fpijax[gsa]".',
    )
    _common(p, "gsa")
    p.set_defaults(handler=cmd_gsa)

    register_identifiability(subparsers)
    register_design(subparsers)


def _prepare(args, command: str):
    config = load_config(args.config, parse_set(args.overrides))
    out = args.out or Path("results") / f"{config.name}-{command}"
    return config, out


def _guard_time(config, args, what: str, fix: str, **work) -> None:
    """Refuse, before anything is computed, work estimated at more than --max-hours
    (:func:`fpijax.config._cost.estimate_work`; DurationError, exit 2)."""
    from fpijax._errors import ConfigError
    from fpijax.config._cost import check_seconds, estimate_work

    max_hours = args.max_hours
    if not (max_hours > 0):  # also NaN
        raise ConfigError(f"--max-hours: got {max_hours!r}; allowed: a number of hours > 0")
    cost = estimate_work(config, **work)
    check_seconds(cost["seconds"], max_hours, f"{what} x {cost['cycles']} cycles",
                  fix + ", or a shorter simulation.t_end", cost["sweep_rate"])


def _refuse_existing(out: Path, force: bool) -> None:
    from fpijax.io._directories import prepare_directory

    prepare_directory(out, force)  # refuse before computing, not after


def _check_forms(config, forms: list[str]) -> list[str]:
    """The distinct --form names, each a plant type that can model the config's plant
    (refused naming the value and the allowed forms, before anything is computed)."""
    from fpijax._errors import ConfigError
    from fpijax.analysis._rank import model_forms

    forms = list(dict.fromkeys(forms))
    if not forms:
        return forms
    allowed = model_forms(config)
    for name in forms:
        if name not in allowed:
            plant = f"plant.type {config.plant_type.name!r}"
            listed = (f"{', '.join(allowed)} (the plant types that can model {plant})"
                      if allowed else f"none: no other plant type can model {plant}")
            raise ConfigError(f"--form: got {name!r}; allowed: {listed}")
    return forms


def cmd_rank(args) -> int:
    config, out = _prepare(args, "rank")
    forms = _check_forms(config, args.forms)
    from fpijax.analysis._rank import STEPS

    count = len(config.plant_type.model_params)
    # Its batch: each step adaptive and not, with up to 3 floors; each form its own batch.
    runs = 2 * count * len(STEPS)
    _guard_time(config, args, f"up to {runs} runs (and their floors)", "no --form",
                points=(runs + 3, *[2 * len(STEPS) + 3] * len(forms)))
    _refuse_existing(out, args.force)
    use_agg()
    from fpijax.analysis._rank import rank

    with_forms = f" and {len(forms)} model form{'s' if len(forms) > 1 else ''}" if forms else ""
    # Other formats are for redirecting into a file: the table alone on stdout.
    progress = sys.stdout if args.format == "text" else sys.stderr
    again = (f", then again at dt/2 = {config.simulation.dt / 2:g} "
             f"{config.plant_type.unit('t')} (--convergence)" if args.convergence else "")
    print(
        f"rank '{config.name}' ({config.plant_type.name}): {count} parameters x "
        f"{len(STEPS)} steps x adaptive on/off = up to {2 * count * len(STEPS)} runs of "
        f"{config.n_cycles} cycles, in one batched call{with_forms}{again}...",
        flush=True, file=progress,
    )
    result = rank(config, forms=forms, convergence=args.convergence,
                  identifiability=args.identifiability)
    result.save(out, force=True)
    tables = {"text": result.table, "markdown": result.markdown, "latex": result.latex,
              "csv": result.csv}
    print(tables[args.format]().rstrip("\r\n"))
    info = result.info
    cost = ""
    if args.convergence:
        cost = (f"; the dt/2 pass took {info['convergence']['seconds']:.1f} s, "
                f"{info['wall_seconds'] / info['plain_seconds']:.1f}x the plain rank's "
                f"{info['plain_seconds']:.1f} s")
    print(
        f"done in {info['wall_seconds']:.1f} s (compile {info['compile_seconds']:.1f} s){cost}"
        f"; results written to {out}/ (rank.json, rank.csv, rank.png)", file=progress,
    )
    if args.identifiability:
        ident = result.info["identifiability"]
        print(f"identifiability columns: {ident['wall_seconds']:.1f} s (compile "
              f"{ident['compile_seconds']:.1f} s)", file=progress)
    return 0


def cmd_sensitivity(args) -> int:
    config, out = _prepare(args, "sensitivity")
    from fpijax.analysis._sensitivity import plant_keys, sensitivity

    keys = len(plant_keys(config))
    _guard_time(config, args, f"the run and its floor with {keys} forward-mode tangents",
                "a larger simulation.dt", runs=2, tangents=keys)
    _refuse_existing(out, args.force)
    use_agg()

    print(
        f"sensitivity '{config.name}' ({config.plant_type.name}): computing d summary / d ln p "
        f"for {len(plant_keys(config))} plant keys over {config.n_cycles} cycles "
        "(forward mode; compiling can take tens of seconds)...",
        flush=True,
    )
    result = sensitivity(config, progress=True)
    result.save(out, force=True)
    print(
        f"done in {result.timings['wall_seconds']:.1f} s (compile "
        f"{result.timings.get('compile_seconds', float('nan')):.1f} s); summaries: "
        + ", ".join(f"{k} {v:.4e}" for k, v in result.values.items())
    )
    if result.summary.get("diverged"):
        print(
            f"warning: the run diverges at t = {result.summary['t_diverged']} "
            f"{config.plant_type.unit('t')}; the "
            "derivatives cover the cycles before it"
        )
    print(result.table())
    print(f"results written to {out}/ (sensitivity.json, sensitivity.png)")
    return 0


def cmd_identify(args) -> int:
    config, out = _prepare(args, "identify")
    from fpijax.analysis._identify import parse_identify

    spec = parse_identify(config)
    fits = spec.steps + 1 + 2 * len(spec.params)  # the steps and the identifiability probes
    _guard_time(config, args, f"{fits} runs with {len(spec.params)} tangents each",
                "fewer identify.steps", runs=fits, tangents=len(spec.params))
    _refuse_existing(out, args.force)
    use_agg()
    from fpijax.analysis._identify import identify, loss_doc

    print(
        f"identify '{config.name}' ({config.plant_type.name}): fitting "
        f"{', '.join(spec.params)} to the plant from "
        f"{loss_doc(spec.loss, config.plant_type)}; {spec.optimizer} on "
        f"{'ln p' if spec.log else 'p'}, learning rate {spec.learning_rate:g}, "
        f"{spec.steps} steps, {config.n_cycles} cycles per run",
        flush=True,
    )
    result = identify(config, progress=True)
    result.save(out, force=True)
    print(result.report())
    print(f"results written to {out}/ (identify.json, identify.png)")
    return 0


def cmd_gsa(args) -> int:
    config, out = _prepare(args, "gsa")
    from fpijax.analysis._gsa import parse_gsa, require_salib

    spec = parse_gsa(config)
    require_salib()
    samples = spec.evaluations + len(spec.keys) * spec.oat_points
    _guard_time(config, args, f"{samples} runs (and their floor)", "fewer gsa.samples",
                points=samples + 1)
    _refuse_existing(out, args.force)
    use_agg()
    from fpijax.analysis._gsa import gsa

    print(
        f"gsa '{config.name}' ({config.plant_type.name}): computing {spec.method} indices from "
        f"{spec.samples} samples of {len(spec.keys)} parameters = {spec.evaluations} runs (+ "
        f"{len(spec.keys) * spec.oat_points} one-at-a-time) x {config.n_cycles} cycles",
        flush=True,
    )
    result = gsa(config, progress=True)
    result.save(out, force=True)
    t = result.timings
    print(
        f"done in {t['wall_seconds']:.1f} s (compile {t['compile_seconds']:.1f} s, run "
        f"{t['run_seconds']:.1f} s); {result.diverged} of {spec.evaluations} samples "
        "diverged"
    )
    if result.diverged:
        print(
            "warning: diverged samples enter the indices with their summaries over the "
            "cycles before the divergence"
        )
    print(result.table())
    print(f"results written to {out}/ (gsa.json, gsa.png, samples.npz)")
    return 0


def register_identifiability(subparsers) -> None:
    """Add the ``identifiability`` subcommand."""
    p = subparsers.add_parser(
        "identifiability",
        help="can this experiment learn the plant parameters? (Fisher information, autodiff)",
        description="Differentiate the measured signals of the config's exact-model floor run "
        "(closed loop, or its recorded input replayed open loop) with respect to ln p of "
        "every plant parameter, and read the Fisher information at the given noise: the "
        "Cramér–Rao relative standard deviation sd of each parameter (learnable at sd <= "
        "10 %), its sensitivity delta, the collinearity index gamma of the set, of every "
        "pair and of the worst triple (gamma >= 10: the errors compensate each other), and "
        "the combinations the experiment cannot see. Writes identifiability.json and "
        "identifiability.png. The settings may also come from the config's "
        "identifiability: section (keys, measure, noise, loop, sample_interval).",
    )
    _common(p, "identifiability")
    p.add_argument("--key", dest="keys", action="append", default=None, metavar="KEY",
                   help="a plant.* key to study (repeatable; default: every one whose "
                   "model value is not 0)")
    p.add_argument("--measure", action="append", default=None, metavar="SIGNAL",
                   help="a measured signal: y, Q (closed loop only), or a state or output "
                   "name (repeatable; default y and Q closed loop, y open loop)")
    p.add_argument("--noise", action="append", default=None, metavar="SIGNAL=SIGMA",
                   help="noise level of a measured signal in its unit (repeatable; default "
                   "1 %% of its largest magnitude over the run)")
    p.add_argument("--loop", choices=("closed", "open"), default=None,
                   help="closed: the controller runs (default); open: the floor run's "
                   "recorded input replayed on the plant")
    p.add_argument("--sample-interval", type=float, default=None, metavar="DT",
                   help="time between the samples the noise refers to (default t_end/1000)")
    p.set_defaults(handler=cmd_identifiability)


def _noise_arguments(items):
    """``["y=1e-4", ...]`` → {"y": 1e-4} (refused naming the item)."""
    from fpijax._errors import ConfigError

    if items is None:
        return None
    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        try:
            out[name] = float(text) if sep else None
        except ValueError:
            out[name] = None
        if out[name] is None:
            raise ConfigError(f"--noise: got {item!r}; allowed: SIGNAL=SIGMA, e.g. y=1.0e-4")
    return out


def cmd_identifiability(args) -> int:
    config, out = _prepare(args, "identifiability")
    from fpijax.analysis._identifiability import parse_spec

    given = dict(keys=args.keys, measure=args.measure, noise=_noise_arguments(args.noise),
                 loop=args.loop, sample_interval=args.sample_interval)
    spec = parse_spec(config, **given)
    _refuse_existing(out, args.force)
    use_agg()
    from fpijax.analysis._identifiability import identifiability

    print(
        f"identifiability '{config.name}' ({config.plant_type.name}): d signals / d ln p of "
        f"{len(spec.keys)} parameters, {spec.loop} loop, measuring {', '.join(spec.measure)}, "
        f"over {config.n_cycles} cycles (forward mode; compiling can take tens of seconds)...",
        flush=True,
    )
    result = identifiability(config, **given)
    result.save(out, force=True)
    print(result.table())
    t = result.timings
    print(f"done in {t['wall_seconds']:.1f} s (compile {t.get('compile_seconds', 0.0):.1f} s); "
          f"results written to {out}/ (identifiability.json"
          + (", identifiability.png)" if result.ok else ")"))
    return 0 if result.ok else 1


def register_design(subparsers) -> None:
    """Add the ``design`` subcommand."""
    p = subparsers.add_parser(
        "design",
        help="which nominal trajectory makes these parameters learnable? (optax, autodiff)",
        description="Choose the nominal's parameters (--vary KEY=LO:HI) that minimise the "
        "largest Cramér–Rao sd of the --for keys (or, with --criterion D, log det of their "
        "block of the inverse Fisher information) of the config's identifiability "
        "experiment, its noise levels kept at the config's. Several starts run as one batch "
        "(Adam on a bounded transform, second-order gradients through the loop), under a "
        "force limit (default 2 x the preset floor run's largest |Q|) without divergence or "
        "overflow. Writes design.json, design.yaml (runnable by fpijax rank) and design.png.",
    )
    _common(p, "design")
    p.add_argument("--for", dest="for_keys", action="append", required=True, metavar="KEY",
                   help="a plant.* key to make learnable (repeatable)")
    p.add_argument("--vary", action="append", required=True, metavar="NOMINAL_KEY=LO:HI",
                   help="a nominal key and its range, e.g. nominal.amplitude=0.1:2 "
                   "(repeatable)")
    p.add_argument("--criterion", choices=("sd", "D"), default="sd",
                   help="sd: minimise the largest sd (default); D: log det of the FIM^-1 block")
    p.add_argument("--force-limit", default=None, metavar="Q",
                   help="max |Q| per input component, or none (default: design.force_limit, "
                   "else 2 x the preset floor run's)")
    p.add_argument("--starts", type=int, default=None, metavar="N",
                   help="starts run as one batch (default: design.starts, else 8)")
    p.add_argument("--steps", type=int, default=None, metavar="N",
                   help="Adam steps (default: design.steps, else 40)")
    p.set_defaults(handler=cmd_design)


def cmd_design(args) -> int:
    config, out = _prepare(args, "design")
    from fpijax.analysis._design import parse_settings, parse_vary

    parse_vary(config, args.vary)
    parse_settings(config, starts=args.starts, steps=args.steps, force_limit=args.force_limit)
    _refuse_existing(out, args.force)
    use_agg()
    from fpijax.analysis._design import design

    print(f"design '{config.name}' ({config.plant_type.name}) for {', '.join(args.for_keys)}, "
          f"varying {', '.join(args.vary)} ({config.n_cycles} cycles; compiling the "
          "second-order program can take minutes)...", flush=True)
    result = design(config, for_keys=args.for_keys, vary=args.vary, criterion=args.criterion,
                    force_limit=args.force_limit, starts=args.starts, steps=args.steps,
                    progress=True)
    result.save(out, force=True)
    print(result.table())
    t = result.timings
    print(f"done in {t['wall_seconds']:.1f} s (compile {t['compile_seconds']:.1f} s, "
          f"{t['iterations']} iterations {t['run_seconds']:.1f} s); results written to {out}/ "
          "(design.json, " + ("design.yaml, " if result.feasible else "") + "design.png)")
    return 0 if result.feasible else 1
