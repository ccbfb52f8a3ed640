name: bergman_form
description: >
  A model of the wrong form: Bergman's patient is controlled through bergman_linear, whose
  insulin action X·G is linearised at the basal glucose (X·Gb), every parameter exact.
  Without a meal the linearisation is exact at the basal level, and the form error grows
  as the glucose target (nominal.target) falls away from it: sigma_d max is 2.4x its own
  floor (bergman_linear controlling itself) at a 130 mg/dL target and 41x at 60 mg/dL,
  mismatch_rel 0.29 to 5.1, while the adaptive controller keeps the error at 0.0067 to
  0.052 mg/dL. `fpijax run` (target 100 mg/dL) reads a ratio of 12.
plant: {type: bergman}
model: {type: bergman_linear}
sweep:
  nominal.target: {start: 60.0, stop: 130.0, num: 8}   # mg/dL, from 140 (the basal Gb)
