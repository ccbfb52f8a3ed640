name: bergman_form
description: >
  A model of the wrong form: Bergman's patient is controlled through bergman_linear, whose
  insulin action X·G is linearised at the basal glucose (X·Gb), every parameter exact.
  DESCRIPTION_BERGMAN
plant: {type: bergman}
model: {type: bergman_linear}
sweep:
  initial.M: {start: 0.0, stop: 6.0, num: 7}   # the meal: glucose appearance at t = 0
