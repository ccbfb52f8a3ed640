name: bergman_meal
description: >
  Bergman's model with a meal the model knows nothing of (model.w = 0, an error of model
  form): the patient starts with a glucose appearance rate of 3.0 mg/dL/min. `fpijax run`
  (plant w = 1) shows glucose rising to about 162 mg/dL before insulin brings it down: a
  maximum error of 22.5 mg/dL, sigma_d max 0.0138 rad. `fpijax sweep` scales the meal's
  effect with the plant's w: error and sigma_d grow linearly, 2.25 mg/dL and 1.38e-3 rad
  per 0.1 of w.
plant: {type: bergman}
model: {w: 0.0}
initial: {M: 3.0}
sweep:
  plant.w: {start: 0.0, stop: 2.0, num: 21}   # w = 0 is the model's (no meal effect)
