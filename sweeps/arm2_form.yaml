name: arm2_form
description: >
  A model of the wrong form: the two-link arm is controlled through a model without its
  Coriolis and centrifugal terms (model.type arm2_no_coriolis), every parameter exact.
  DESCRIPTION_ARM2
plant: {type: arm2}
model: {type: arm2_no_coriolis}
sweep:
  nominal.omega: {start: 0.25, stop: 2.0, num: 8}   # both joints at the same rate (rad/s)
