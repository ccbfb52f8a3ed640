name: bergman_p3
description: >
  Bergman's model: the patient's insulin sensitivity p3 from a quarter to four times the
  model's 5.035e-5. sigma_d max rises on both sides, faster below (2.3e-3 rad at 0.5x,
  1.2e-3 rad at 2x); the tracking error stays under 0.45 mg/dL throughout, until at 4x the
  deformation overflows (circled) and the error jumps to 39 mg/dL.
plant: {type: bergman}
sweep:
  plant.p3: {relative: [0.25, 4.0], num: 33, scale: log}   # the model's p3 is point 16
