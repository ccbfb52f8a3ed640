name: bergman_VI
description: >
  Bergman's model: the insulin distribution volume VI against the model's 12000 mL
  (it scales the infusion's effect, as body weight would). sigma_d max reaches 1.6e-3 rad
  at half and 3.2e-3 rad at twice the model's volume; the tracking error stays below
  0.53 mg/dL over the whole factor-4 range.
plant: {type: bergman}
sweep:
  plant.VI: {relative: [0.25, 4.0], num: 33, scale: log}   # 12000 mL is point 16
