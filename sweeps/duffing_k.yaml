name: duffing_k
description: >
  Duffing oscillator: the exact plant's linear stiffness k against the model's 1 N/m, down
  to a double-well plant (k < 0). sigma_d max is 0.01 rad per N/m of error, the same per
  unit as k3's (sweeps/duffing_k3.yaml: x and x^3 share the 1 m amplitude), so per
  relative error k matters ten times less: its model value is ten times smaller.
plant: {type: duffing}
sweep:
  plant.k: {start: -1.0, stop: 3.0, num: 41}   # the model's 1 N/m is point 20
