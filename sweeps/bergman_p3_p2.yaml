name: bergman_p3_p2
description: >
  Bergman's model, a 2-D map: insulin sensitivity p3 against the remote-insulin decay p2,
  each from a quarter to four times the model's. The valley runs along the diagonal: a
  patient whose p3 and p2 are both twice the model's reads sigma_d max 4.0e-4 rad, against
  1.2e-3 (p3 alone) and 2.2e-3 rad (p2 alone). Steady state depends only on p3/p2, so the
  ratio is what this control situation identifies. At 4x p3 every p2 overflows (circled).
plant: {type: bergman}
sweep:
  plant.p3: {relative: [0.25, 4.0], num: 21, scale: log}   # the model's p3 is row 10
  plant.p2: {relative: [0.25, 4.0], num: 21, scale: log}   # the model's p2 is column 10
