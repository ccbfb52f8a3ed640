"""An extender's research package, with zero edits to fpijax (issue 17's "done when").

One installed distribution declares, one file each, an adaptive law with a sweepable
parameter (entry-point group ``fpijax.laws``), a kinematic design (``fpijax.kinematics``)
and a nominal (``fpijax.nominals``). A YAML config selects all three by name
(``controller.law``, ``controller.kinematic``, ``nominal.kind``) and sweeps the law's
parameter, through ``fpijax.sweep(path)`` and through the CLI in a fresh process.

The expectation is independent of the extender's code: its law scales the rotation's λ by
``ext_gain``, so each point must equal the *shipped* rotation law at λ·gain on the same
kinematic design and nominal (gain 1, the neutral value, is the rotation itself), and the
points must differ from each other. The distribution is laid out as pip would install it
(tests/helpers.py), and ``importlib.metadata`` discovers it on ``sys.path``.
"""

import os
import subprocess
import sys
import textwrap

import numpy as np
from helpers import fake_distribution

import fpijax

LAW_FILE = textwrap.dedent(
    """
    \"\"\"ext_gain: the rotation with its step fraction scaled, λ·ext_gain.\"\"\"
    import fpijax
    from fpijax.laws import rotation


    def update(state, r_des, p, n, tau):
        q = rotation.LAW.param_type(lam=p.lam * p.ext_gain, D=p.D)
        return rotation.update(state, r_des, q, n, tau)


    LAW = fpijax.Law(
        name="ext_gain",
        init=rotation.init,
        update=update,
        observe=rotation.observe,
        params={
            "lam": rotation.LAW.params["lam"],
            "ext_gain": fpijax.Param(1.0, "", 0.0, 2.0, "factor on lam (1: the rotation)"),
        },
        uses=("D",),
        doc="the rotation with lam scaled by ext_gain",
    )
    """
)

KINEMATIC_FILE = textwrap.dedent(
    """
    \"\"\"ext_binomial: r + 1 equal poles -Λ, coefficients of (s + Λ)^(r+1) by binomials.\"\"\"
    from math import comb

    import fpijax


    def prepare(p, r):
        lam = p.Lambda[0]
        return tuple(comb(r + 1, k) * lam ** (r + 1 - k) for k in range(r + 1))  # c_0 … c_r


    def desired(top, errors, E, c, n, tau):
        out = top
        for j in reversed(range(len(errors))):
            out = out + c[j + 1] * errors[j]
        return out + c[0] * E


    KINEMATIC = fpijax.Kinematic(
        name="ext_binomial", prepare=prepare, desired=desired, lambda_list=False,
        doc="r + 1 equal poles -Lambda, with integral action",
    )
    """
)

NOMINAL_FILE = textwrap.dedent(
    """
    \"\"\"ext_cosine: y_N = amplitude·(1 − cos(omega·t)), derivatives in closed form.\"\"\"
    import fpijax
    from fpijax._jnp import jnp


    def chain(_, t, p, order, offset):
        angle = p.omega * t
        c, s = jnp.cos(angle), jnp.sin(angle)
        cycle = (c, -s, -c, s)  # d^j/dθ^j cos θ
        out, scale = [p.amplitude * (1.0 - c)], -p.amplitude
        for j in range(1, order + 1):
            scale = scale * p.omega
            out.append(scale * cycle[j % 4])
        return tuple(out)


    NOMINAL = fpijax.Nominal(
        name="ext_cosine",
        params={
            "amplitude": fpijax.Param(0.1, "{y}", 0.0, 10.0, "amplitude"),
            "omega": fpijax.Param(2.0, "rad/{t}", 0.0, 100.0, "angular frequency"),
        },
        chain=chain,
        doc="amplitude (1 - cos(omega t)): starts at rest",
    )
    """
)

ENTRY_POINTS = (
    "[fpijax.laws]\next_gain = ext_research_law:LAW\n"
    "[fpijax.kinematics]\next_binomial = ext_research_kinematic:KINEMATIC\n"
    "[fpijax.nominals]\next_cosine = ext_research_nominal:NOMINAL\n"
)

GAINS = [0.5, 1.0, 1.5]  # λ = 0.5 by default: the rotation at λ = 0.25, 0.5 (neutral), 0.75

CONFIG = (
    "plant: {type: duffing, k3: 15.0}\n"  # the model keeps k3 = 10: a parameter error
    "controller: {law: %s, kinematic: ext_binomial, Lambda: 5.0}\n"
    "nominal: {kind: ext_cosine, amplitude: 0.2, omega: 3.0}\n"
    "simulation: {t_end: 1.0}\n"
    "sweep:\n  %s: {values: %s}\n"
)


def install(site):
    """The distribution ``ext-research-law``: its three modules and their entry points."""
    site.mkdir()
    fake_distribution(site, "ext_research_law", LAW_FILE, ENTRY_POINTS)
    (site / "ext_research_kinematic.py").write_text(KINEMATIC_FILE)
    (site / "ext_research_nominal.py").write_text(NOMINAL_FILE)


def numbers(summary):
    """The numeric summaries, by name (flags included, as 0/1)."""
    return {k: np.asarray(v, float) for k, v in summary.items()
            if np.asarray(v).dtype.kind in "biuf"}


def test_an_installed_law_kinematic_and_nominal_are_selected_and_swept_from_yaml(
    tmp_path, monkeypatch
):
    site = tmp_path / "site"
    install(site)
    monkeypatch.syspath_prepend(str(site))  # as pip would: the folder is on sys.path
    extender = tmp_path / "extender.yaml"
    extender.write_text(CONFIG % ("ext_gain", "controller.ext_gain", GAINS))
    reference = tmp_path / "rotation.yaml"
    reference.write_text(CONFIG % ("rotation", "controller.lam", [0.5 * g for g in GAINS]))

    swept = fpijax.sweep(extender)
    cfg = swept.config
    assert (cfg.controller.law, cfg.controller.kinematic, cfg.nominal.kind) == (
        "ext_gain", "ext_binomial", "ext_cosine")
    got, want = numbers(swept.summary), numbers(fpijax.sweep(reference).summary)
    assert set(got) == set(want) and {"sigma_d_max", "error_max", "sigma_d_ratio"} <= set(got)
    for name, value in want.items():
        np.testing.assert_allclose(got[name], value, rtol=1e-12, atol=0, err_msg=name)
    s = got["sigma_d_max"]
    assert s.shape == (3,) and np.isfinite(s).all() and len(np.unique(s)) == 3
    assert len(np.unique(got["error_max"])) == 3 and not got["diverged"].any()

    # The CLI in a fresh process finds the same package and writes the same numbers.
    path = os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH", "")) if p)
    out = tmp_path / "out"
    proc = subprocess.run(  # `python -m fpijax.cli` is the `fpijax` script's entry point
        [sys.executable, "-m", "fpijax.cli", "sweep", str(extender), "--out", str(out)],
        capture_output=True, text=True, env={**os.environ, "PYTHONPATH": path},
        timeout=600, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(out / "summary.npz") as data:
        for name in ("sigma_d_max", "error_max", "sigma_d_ratio"):
            np.testing.assert_allclose(data[name], got[name], rtol=1e-12, atol=0,
                                       err_msg=name)
