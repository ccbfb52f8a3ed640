name: bergman_Gb
description: >
  Bergman's model: the patient's basal glucose Gb against the model's 140 mg/dL, over a
  factor 2 each way. This is where the tracking suffers: 4.4 % off (134 or 146 mg/dL)
  already gives a maximum error of 1.5-1.6 mg/dL, 30 % off about 11 mg/dL; sigma_d max is
  2.6e-4-3.1e-4 rad at 4.4 % off, 2.2e-3 and 5.4e-3 rad at 0.71x and 1.41x.
plant: {type: bergman}
sweep:
  plant.Gb: {relative: [0.5, 2.0], num: 33, scale: log}   # 140 mg/dL is point 16
