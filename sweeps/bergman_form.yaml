name: bergman_form
description: >
  A model of the wrong form: Bergman's patient is controlled through bergman_linear, whose
  insulin action X·G is linearised at the basal glucose (X·Gb), every parameter exact.
  DESCRIPTION_BERGMAN
plant: {type: bergman}
model: {type: bergman_linear}
sweep:
  nominal.target: {start: 60.0, stop: 130.0, num: 8}   # mg/dL, from 140 (the basal Gb)
