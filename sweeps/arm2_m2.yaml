name: arm2_m2
description: >
  Two-link arm: the exact plant's second mass m2 (a payload) against the model's 1 kg.
  sigma_d max rises on both sides: 0.137 rad at 2.06 kg, 0.071 rad at 0.45 kg. A model about
  4x too heavy (m2 <= 0.255 kg) overflows in nearly every cycle (circled), and the tracking
  error jumps from 1e-4 to 0.27-0.29 rad.
plant: {type: arm2}
sweep:
  plant.m2: {start: 0.2, stop: 5.0, num: 41, scale: log}   # 1 kg is point 20
