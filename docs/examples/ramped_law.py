"""A user adaptive law: the paper's rotation with its step fraction ramped in over K cycles,

    λ_n = λ·min(1, (n + 1)/K),

so the adaptation starts gently. K is the law's own key ``controller.ramp_K``: it is
validated, listed by ``fpijax keys`` and swept like any other key. K = 1 is the rotation.

Run it: ``python docs/examples/ramped_law.py``.
"""

import jax.numpy as jnp

import fpijax
from fpijax.laws import rotation


def update(state, r_des, p, n, tau):
    """The rotation's update with λ_n in place of λ (``n``: the cycle index)."""
    lam = p.lam * jnp.minimum(1.0, (n + 1) / p.ramp_K)
    return rotation.update(state, r_des, rotation.LAW.param_type(lam=lam, D=p.D), n, tau)


RAMPED = fpijax.Law(
    name="ramped_rotation",
    doc="the rotation with lam ramped in over ramp_K cycles",
    init=rotation.init,
    update=update,
    observe=rotation.observe,
    sigma_d=rotation.sigma_d,  # the same state as the rotation's: its σ_d shortcut holds
    params={
        "lam": rotation.LAW.params["lam"],
        "ramp_K": fpijax.Param(1.0, "cycles", 1.0, 1e9, "cycles over which lam ramps in"),
    },
    uses=("D",),
)

if __name__ == "__main__":
    plain = fpijax.run({"plant": {"m2": 1.5}, "simulation": {"t_end": 2.0}})
    swept = fpijax.sweep({
        "plant": {"m2": 1.5},
        "controller": {"law": RAMPED},  # the object itself; its name is registered
        "simulation": {"t_end": 2.0},
        "sweep": {"controller.ramp_K": {"values": [1, 10, 100, 1000]}},
    })
    print("rotation:         sigma_d_max", plain.summary["sigma_d_max"])
    for K, s in zip(swept.axes[0].values, swept.summary["sigma_d_max"]):
        print(f"ramped, K = {K:>4g}: sigma_d_max {s}")
