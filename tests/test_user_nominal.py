"""The README's user nominal (docs/examples/user_nominal.py): a clinician's glucose target
from a Python function of t, run against the shipped bergman plant."""

import contextlib
import io
import re

import numpy as np
from user_nominal_example import example

import fpijax


def logistic_and_rate(t, start, hold, t_mid, width):
    """The target and its time derivative, differentiated by hand (the reference)."""
    e = np.exp((t - t_mid) / width)
    return hold + (start - hold) / (1.0 + e), -(start - hold) * e / (width * (1.0 + e) ** 2)


def test_the_example_runs_adapts_and_refuses_the_kinked_target():
    ns = example()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        result, fixed = ns["main"]()
    s = result.summary
    assert not s["diverged"] and not fixed["diverged"]
    # The model's insulin action is twice the patient's: adaptation beats no adaptation.
    assert s["error_max"] < 0.5 * fixed["error_max"]
    assert s["sigma_d_ratio"] > 2.0  # a parameter error, well above the exact-model floor
    text = out.getvalue()
    refused = re.search(r"derivative of order (\d) jumps between t = ([\d.]+) and ([\d.]+) min",
                        text)
    assert refused, text
    assert refused.group(1) == "1"
    assert float(refused.group(2)) <= 120.0 <= float(refused.group(3))


def test_the_feed_forward_is_the_profile_and_its_hand_derivative():
    ns = example()
    run = fpijax.run(ns["CONFIG"], simulation__t_end=240.0)
    t = run.traces["t"]
    y, rate = logistic_and_rate(t, 160.0, 110.0, 120.0, 15.0)
    np.testing.assert_allclose(run.traces["G_nominal"], y, rtol=1e-13)
    np.testing.assert_allclose(run.traces["G_nominal_rate"], rate, rtol=1e-10, atol=1e-14)
