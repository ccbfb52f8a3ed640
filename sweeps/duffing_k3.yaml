name: duffing_k3
description: >
  Duffing oscillator: the exact plant's cubic stiffness k3 against the model's 10 N/m^3.
  sigma_d max grows linearly with the error, about 0.01 rad per N/m^3 on both sides (the
  force error k3·x^3 at the 1 m amplitude, over D = 100); a linear plant (k3 = 0) reads
  0.10 rad. No point diverges.
plant: {type: duffing}
sweep:
  plant.k3: {start: 0.0, stop: 30.0, num: 31}   # the model's 10 N/m^3 is point 10
