name: m2
description: >
  The paper's §4.1.3: the exact plant's m2 differs from the model's (1 kg). The
  significance of that error rises on both sides of the model's value, and is larger than
  that of the same relative error in m1 (compare sweeps/m1.yaml).
sweep:
  plant.m2: {start: 0.5, stop: 2.0, num: 61}
