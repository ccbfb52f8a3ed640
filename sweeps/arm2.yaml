name: arm2
description: >
  The planar two-link arm (docs/method.md, two inputs and two outputs): the exact plant's
  second link carries 1.5 kg, the model's 1 kg. Over the 10 s two-joint sine the adaptive
  controller keeps both joints within 1e-4 rad (sigma_d max 0.064 rad against the exact
  model's 1.3e-4 rad). Run figures draw one curve per joint (q1, q2).
plant: {type: arm2, m2: 1.5}
