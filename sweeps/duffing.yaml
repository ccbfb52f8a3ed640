name: duffing
description: >
  The Duffing oscillator (docs/method.md) with a parameter error: the exact plant's cubic
  stiffness k3 is 15 N/m^3, the model keeps the plant type's 10 N/m^3. `fpijax run` gives
  sigma_d max 0.050 rad and a tracking error of 1.6e-4 m over the 20 s sine (the exact
  model's floor: 6.1e-5 rad, 1.6e-5 m); `fpijax sensitivity` ranks k3 first, then k and m
  (about 12x less), then b.
plant: {type: duffing, k3: 15.0}
