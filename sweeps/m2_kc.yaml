name: m2_kc
description: >
  A 2-D significance map: the exact plant's m2 against its compression stiffness kc, on
  the bilinear, unbiased base of sweeps/compression.yaml. Where both are wrong the errors
  compound; the soft-spring corner diverges and is marked.
plant: {k6: 0.0, kc: 1.0e+4, eps: 1.0e-3}
model: {k6: 0.0, kc: 1.0e+4, eps: 1.0e-3}
nominal: {shift: 0.0}
sweep:
  plant.m2: {start: 0.5, stop: 2.0, num: 16}
  plant.kc: {start: 2.0e+3, stop: 5.0e+4, num: 17, scale: log}
