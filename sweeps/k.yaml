name: k
description: >
  The paper's §4.1.4: both spring stiffnesses of the exact plant, k1 and k2, differ from
  the model's (100 N/m) by the same factor. The errors deform r_des strongly; the metric
  rises steeply on both sides of the model's value.
sweep:
  # Geometric spacing puts the model's 100 N/m at the centre point (index 15).
  k: {keys: [plant.k1, plant.k2], start: 50.0, stop: 200.0, num: 31, scale: log}
