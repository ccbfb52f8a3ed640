name: arm2_form
description: >
  A model of the wrong form: the two-link arm is controlled through a model without its
  Coriolis and centrifugal terms (model.type arm2_no_coriolis), every parameter exact.
  `fpijax run` (the default nominal, omega 1.0 and 1.5 rad/s) reads sigma_d max 0.0285 rad,
  200x its own floor (the model controlling itself, 1.43e-4 rad), yet the adaptive
  controller keeps the error at 1.1e-4 rad against 6.7e-3 rad without adaptation: the
  Coriolis terms matter to the model, and the adaptation hides them from the tracking.
  `fpijax sweep` drives both joints at one rate omega: the ratio rises from 49 at 0.25 rad/s
  to 397 at 2 rad/s and the error from 4.4e-6 to 2.9e-4 rad, while mismatch_rel stays at
  1.86-1.92 (the dropped terms grow as omega^2, like the response the task demands).
plant: {type: arm2}
model: {type: arm2_no_coriolis}
sweep:
  nominal.omega: {start: 0.25, stop: 2.0, num: 8}   # both joints at the same rate (rad/s)
