"""The adaptive-law interface (docs/method.md), in the style of optax's GradientTransformation.

A law turns the kinematic block's desired response r_des into the deformed response r_def
that the model inverse receives. It is three pure functions over a NamedTuple state:

    state = law.init(zero)                         # zero: a 0 of the signal's shape
    r_def, phi, overflow = law.update(state, r_des, ctrl)
    state = law.observe(state, r_real, r_def, ctrl)   # after the plant responded

``ctrl`` is the run's controller parameters. ``phi`` is the law's adaptation angle (rad; 0
for laws without one) and ``overflow`` whether an input was clipped. The cycle applies the
law only while adapting (``controller.adaptive`` and n ≥ ``controller.start``) and observes
the r_def actually used. The metrics never see the law's state.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple


class AdaptiveLaw(NamedTuple):
    name: str
    init: Callable
    update: Callable
    observe: Callable
