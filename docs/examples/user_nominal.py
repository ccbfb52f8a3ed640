"""A user nominal: a clinician's glucose target, written as a Python function of t.

The target descends smoothly from 160 to 110 mg/dL around t_mid = 90 min, then holds. It is
a logistic, so it is C^∞: its derivatives up to bergman's relative order 3, which fpijax
takes by autodiff, are the true feed-forward. The same target written piecewise-linearly
(the way it is often drawn) is refused before anything runs, naming the kink's time.

    python docs/examples/user_nominal.py
"""

import jax.numpy as jnp

import fpijax


def glucose_target(t, p):
    """Target glucose (mg/dL) at t (min): a logistic descent from p.start to p.hold."""
    return p.hold + (p.start - p.hold) / (1.0 + jnp.exp((t - p.t_mid) / p.width))


TARGET = fpijax.Nominal.from_function(
    "glucose_descent",
    glucose_target,
    params={
        "start": fpijax.Param(160.0, "{y}", 40.0, 400.0, "glucose before the descent"),
        "hold": fpijax.Param(110.0, "{y}", 40.0, 400.0, "glucose held after it"),
        "t_mid": fpijax.Param(90.0, "{t}", 0.0, 1.0e4, "middle of the descent"),
        "width": fpijax.Param(15.0, "{t}", 0.0, 1.0e3, "its time scale", positive=True),
    },
    doc="a logistic glucose descent, then a hold",
)

# The same target drawn as two straight lines: a kink at t = 120 min.
KINKED = fpijax.Nominal.from_function(
    "glucose_ramp",
    lambda t, p: jnp.where(t < p.t_end_ramp, 160.0 - 50.0 * t / p.t_end_ramp, 110.0),
    params={"t_end_ramp": fpijax.Param(120.0, "{t}", 0.0, 1.0e4, "end of the ramp",
                                       positive=True)},
)

CONFIG = {
    "name": "glucose_descent",
    # The patient's insulin action p3 is half the model's (the model keeps bergman's default).
    "plant": {"type": "bergman", "p3": 0.5 * 5.035e-5},
    "nominal": {"kind": TARGET, "t_mid": 120.0},
    "simulation": {"t_end": 360.0},
}


def main():
    result = fpijax.run(CONFIG)
    s = result.summary
    print(f"adaptive: error_max {s['error_max']:.3g} mg/dL, sigma_d_ratio {s['sigma_d_ratio']:.3g}")
    fixed = fpijax.run(CONFIG, controller__adaptive=False).summary
    print(f"without adaptation: error_max {fixed['error_max']:.3g} mg/dL")
    try:
        fpijax.run({**CONFIG, "nominal": {"kind": KINKED}})
    except fpijax.NominalError as exc:
        print(f"refused: {exc}")
    return result, fixed


if __name__ == "__main__":
    main()
