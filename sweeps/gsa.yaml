name: gsa
description: >
  Global (Sobol) sensitivity of the significance metrics on the paper preset (10 s runs):
  m1, m2, k1 and kc of the exact plant vary uniformly over +-30 % of their values (the
  model stays at the preset), and the friction b1, whose value is 0, over the absolute
  range [0, 0.3] N s/m. 2048 base samples give 2048 x (5 + 2) = 14336 runs, 35 s to a minute
  on two CPU cores. Needs SALib: pip install "fpijax[gsa]".
gsa:
  method: sobol
  samples: 2048
  params:
    plant.m1: {relative: [0.7, 1.3]}
    plant.m2: {relative: [0.7, 1.3]}
    plant.k1: {relative: [0.7, 1.3]}
    plant.kc: {relative: [0.7, 1.3]}
    plant.b1: {range: [0.0, 0.3]}     # b1 is 0 in the preset: an absolute range
  outputs: [sigma_d_ratio, sigma_d_max, sigma_d_rms, sigma_q_max, error_max]
  seed: 0
