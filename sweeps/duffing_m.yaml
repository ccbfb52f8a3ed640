name: duffing_m
description: >
  Duffing oscillator: the exact plant's mass m against the model's 1 kg, over a factor 5
  each way. sigma_d max rises on both sides (0.0106 rad at m = 2.06 kg, 0.0055 rad at
  0.45 kg) while the tracking error of a lighter plant even falls below the exact-model
  floor: the metric sees the error the tracking hides. Below about 0.25 kg (a model 4x too
  heavy) the deformation hits its bound D in nearly every cycle; those points are circled
  as overflow.
plant: {type: duffing}
sweep:
  plant.m: {start: 0.2, stop: 5.0, num: 41, scale: log}   # 1 kg is point 20
