name: arm2_b
description: >
  Two-link arm: viscous friction in both joints (b1 = b2 = b) that the frictionless model
  leaves out. sigma_d max grows linearly, about 0.067 rad per N m s, while the tracking
  error stays below 3.5e-4 rad up to b = 2 N m s: the adaptive controller absorbs the
  friction, and the metric still reports it.
plant: {type: arm2}
sweep:
  b: {keys: [plant.b1, plant.b2], start: 0.0, stop: 2.0, num: 21}
