name: friction
description: >
  The paper's §5, the "corrupted model form": the exact plant has viscous friction
  (b1 = b2 = b), which the frictionless model cannot represent, on the bilinear base of
  sweeps/compression.yaml. The adaptive controller keeps tracking over the whole range;
  the non-adaptive one diverges from about b = 2 N s/m (flagged points in the map).
plant: {k6: 0.0, kc: 1.0e+4, eps: 1.0e-3}
model: {k6: 0.0, kc: 1.0e+4, eps: 1.0e-3}
nominal: {shift: 0.0}
sweep:
  controller.adaptive: {values: [false, true]}
  b: {keys: [plant.b1, plant.b2], start: 0.0, stop: 5.0, num: 26}
