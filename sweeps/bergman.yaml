name: bergman
description: >
  Bergman's minimal glucose-insulin model (docs/method.md): this patient's insulin sensitivity
  p3 is half the model's. `fpijax run` follows the 140 -> 100 mg/dL approach over 600 min
  with a maximum glucose error of 0.15 mg/dL (sigma_d max 2.3e-3 rad); `fpijax sweep`
  compares it with the non-adaptive controller, whose error reaches 4.4 mg/dL.
plant: {type: bergman, p3: 2.5175e-5}
sweep:
  controller.adaptive: {values: [false, true]}
