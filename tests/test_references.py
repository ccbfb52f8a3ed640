"""fpijax against the oracle (tests/oracle.py), an independent implementation written from
SPEC.md alone.

The oracle is generic (any of the four plants, both laws, the three nominal kinds;
derivatives by Taylor-mode differentiation of the plant's own vector field). It holds
fpijax's engine to 1e-9 relative on held-out cases that fpijax's own tests do not use, and
the sweep engine (chunks, padding, the floor point) on a small grid; that guards every
speed-up of either. (two_mass's closed forms are also held to the performance peers,
tests/test_peers.py.)
"""

import numpy as np
import oracle
import pytest

import fpijax
from fpijax._names import REAL_SUMMARIES

NAMES = list(REAL_SUMMARIES)

# Held-out cases against the oracle (short horizons: the reference is a Python loop,
# 0.2-1 ms per cycle). Each of the four plants away from its model, both laws, the three
# nominal kinds (vdp, sine and approach each on two plants, with every key given), Λ lists
# of r + 1 values, the response at the cycle start, initial.* overrides, a model.* override,
# friction, t_skip, controller.start 0, a non-adaptive run, a run that clips in every
# counted cycle (overflow) and one that diverges.
SPEC_CASES = [
    ("two_mass m2", {"plant.type": "two_mass", "plant.m2": 1.3, "simulation.t_end": 0.2}),
    (
        "two_mass m2 rfpt",
        {
            "plant.type": "two_mass",
            "plant.m2": 1.3,
            "controller.law": "rfpt",
            "simulation.t_end": 0.2,
        },
    ),
    (
        "two_mass sine, friction",
        {
            "plant.type": "two_mass",
            "plant.k2": 120.0,
            "plant.b1": 0.3,
            "nominal.kind": "sine",
            "nominal.amplitude": 0.01,
            "nominal.omega": 5.0,
            "nominal.phase": 0.0,
            "nominal.offset": 0.15,
            "simulation.t_end": 0.2,
        },
    ),
    (
        "two_mass approach",
        {
            "plant.type": "two_mass",
            "plant.k1": 90.0,
            "nominal.kind": "approach",
            "nominal.start": 0.15,
            "nominal.target": 0.16,
            "nominal.tau": 0.1,
            "simulation.t_end": 0.2,
        },
    ),
    (
        "two_mass Lambda list, response start",
        {
            "plant.type": "two_mass",
            "plant.m1": 0.8,
            "controller.Lambda": [15.0, 20.0, 25.0, 30.0, 35.0],
            "controller.response": "start",
            "simulation.t_end": 0.2,
        },
    ),
    (
        "two_mass m2 edges, non-adaptive",
        {
            "plant.type": "two_mass",
            "plant.m2": 0.5,
            "controller.adaptive": False,
            "simulation.t_end": 0.3,
        },
    ),
    ("two_mass m2 2", {"plant.type": "two_mass", "plant.m2": 2.0, "simulation.t_end": 0.3}),
    (
        "two_mass friction b1, b2",
        {"plant.type": "two_mass", "plant.b1": 1.0, "plant.b2": 0.2, "simulation.t_end": 0.3},
    ),
    (
        "two_mass bilinear kc, model kc",
        {
            "plant.type": "two_mass",
            "plant.kc": 4.0e4,
            "plant.k6": 0.0,
            "plant.eps": 1.0e-3,
            "model.kc": 1.0e4,
            "model.k6": 0.0,
            "model.eps": 1.0e-3,
            "nominal.shift": 0.0,
            "simulation.t_end": 0.3,
        },
    ),
    (
        "two_mass diverges",
        {
            "plant.type": "two_mass",
            "plant.m2": 1.3,
            "simulation.error_limit": 5e-6,
            "simulation.t_end": 0.2,
        },
    ),
    ("duffing k3", {"plant.type": "duffing", "plant.k3": 15.0, "simulation.t_end": 0.3}),
    (
        "duffing k3 rfpt, response start",
        {
            "plant.type": "duffing",
            "plant.k3": 15.0,
            "controller.law": "rfpt",
            "controller.response": "start",
            "simulation.t_end": 0.3,
        },
    ),
    (
        "duffing vdp, initial x",
        {
            "plant.type": "duffing",
            "plant.k": 1.5,
            "nominal.kind": "vdp",
            "nominal.m": 1.0,
            "nominal.k": 4.0,
            "nominal.a": 0.5,
            "nominal.mu": 1.0,
            "nominal.x0": 0.5,
            "nominal.v0": 0.0,
            "nominal.shift": 0.0,
            "initial.x": 0.1,
            "simulation.t_end": 0.3,
        },
    ),
    (
        "duffing overflow, t_skip",
        {
            "plant.type": "duffing",
            "plant.m": 1.2,
            "nominal.phase": 1.5,
            "controller.D": 0.8,
            "simulation.t_skip": 0.1,
            "simulation.t_end": 0.3,
        },
    ),
    (
        "duffing non-adaptive",
        {
            "plant.type": "duffing",
            "plant.b": 0.3,
            "controller.adaptive": False,
            "simulation.t_end": 0.3,
        },
    ),
    ("arm2 m2", {"plant.type": "arm2", "plant.m2": 1.4, "simulation.t_end": 0.15}),
    (
        "arm2 m2 rfpt, model b1",
        {
            "plant.type": "arm2",
            "plant.m2": 1.4,
            "model.b1": 0.1,
            "controller.law": "rfpt",
            "simulation.t_end": 0.15,
        },
    ),
    (
        "arm2 approach, Lambda list",
        {
            "plant.type": "arm2",
            "plant.a2": 0.9,
            "nominal.kind": "approach",
            "nominal.start": [0.1, 0.2],
            "nominal.target": [0.5, 0.4],
            "nominal.tau": [0.5, 0.3],
            "controller.Lambda": [8.0, 12.0, 16.0],
            "simulation.t_end": 0.15,
        },
    ),
    ("bergman p3", {"plant.type": "bergman", "plant.p3": 7.0e-5, "simulation.t_end": 120.0}),
    (
        "bergman p3 rfpt, start 0",
        {
            "plant.type": "bergman",
            "plant.p3": 7.0e-5,
            "controller.law": "rfpt",
            "controller.start": 0,
            "simulation.t_end": 120.0,
        },
    ),
    (
        "bergman sine, initial M, Lambda list",
        {
            "plant.type": "bergman",
            "plant.n": 0.11,
            "nominal.kind": "sine",
            "nominal.amplitude": 20.0,
            "nominal.omega": 0.05,
            "nominal.phase": 0.0,
            "nominal.offset": 130.0,
            "initial.M": 3.0,
            "controller.Lambda": [0.04, 0.05, 0.06, 0.07],
            "simulation.t_end": 120.0,
        },
    ),
]

# Measured worst relative deviation over every real summary: 6.4e-12 in the cases without
# rfpt; with rfpt 2.3e-10 (duffing) and 7.3e-8 (bergman, error_max). The rfpt update
# (r_def + K)·(1 + B·tanh(·)) − K with K = −1e4 cancels against |r| ~ 1e-3 (bergman's
# third derivative of G, mg/dL/min³): every cycle rounds r_def to about 1e4·2⁻⁵² = 2e-12
# absolute, and the loop carries that on. The reference itself moves by 1.1e-8 when the
# same update is written without the cancellation, r_def + (r_def + K)·B·tanh(·) (which
# agrees with a long-double evaluation to 2e-11): the 7.3e-8 is the formula's conditioning.
RTOL = 1e-9
RTOL_RFPT = 1e-6


# The oracle's arm2 loop takes 20 s a case on 2 cores: one arm2 case stays in the unmarked
# suite, the other (its approach and Λ list are checked on two_mass there too) runs slow.
SLOW_CASES = {"arm2 approach, Lambda list"}


@pytest.mark.parametrize("overrides", [
    pytest.param(over, id=label, marks=[pytest.mark.slow] if label in SLOW_CASES else [])
    for label, over in SPEC_CASES
])
def test_fpijax_equals_oracle(overrides):
    ref = oracle.simulate(dict(overrides))
    got = fpijax.run(None, **overrides).summary
    rtol = RTOL_RFPT if overrides.get("controller.law") == "rfpt" else RTOL
    for name in NAMES:
        np.testing.assert_allclose(got[name], ref[name], rtol=rtol, atol=0, err_msg=name)
    assert got["overflow"] == ref["overflow"]
    assert got["diverged"] == ref["diverged"]
    # t_diverged is NaN where the run did not diverge (the oracle says None)
    if ref["t_diverged"] is None:
        assert np.isnan(got["t_diverged"])
    else:
        assert got["t_diverged"] == ref["t_diverged"]


def test_sweep_engine_equals_oracle():
    """fpijax.sweep in chunks of 2 (padded, with the floor point) against the oracle per point."""
    m2 = [0.5, 0.9, 1.6, 2.0, 1.3]
    t_end = 0.2
    result = fpijax.sweep(
        {"simulation": {"t_end": t_end}, "sweep": {"plant.m2": {"values": m2}}}, batch_size=2
    )
    for i, v in enumerate(m2):
        ref = oracle.simulate({"plant.m2": v, "simulation.t_end": t_end})
        for name in NAMES:
            np.testing.assert_allclose(
                result.summary[name][i], ref[name], rtol=RTOL, atol=0, err_msg=f"{name} at m2={v}"
            )
        assert result.summary["overflow"][i] == ref["overflow"]
