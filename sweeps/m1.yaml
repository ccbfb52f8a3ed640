name: m1
description: >
  The paper's §4.1.2: the exact plant's m1 differs from the model's (1 kg). Its
  significance stays small: about 2.5x below that of m2 at the same relative error
  (compare sweeps/m2.yaml, same range).
sweep:
  plant.m1: {start: 0.5, stop: 2.0, num: 61}
