name: compression
description: >
  The paper's §4.1.5: the strongly asymmetric "bilinear" spring (k6 = 0, kc >> k1), with
  no bias (shift 0) so that spring 1 works in its stiff transition region. Now the
  compression stiffness matters: the metric rises away from the model's kc = 1e4 N/m, and
  soft plant springs (kc below about 2.5e3 N/m) make the loop diverge; those points are
  flagged in the map.
plant: {k6: 0.0, kc: 1.0e+4, eps: 1.0e-3}
model: {k6: 0.0, kc: 1.0e+4, eps: 1.0e-3}
nominal: {shift: 0.0}
sweep:
  # Symmetric in log around the model's 1e4 N/m, which is the centre point (index 15).
  plant.kc: {start: 2.0e+3, stop: 5.0e+4, num: 31, scale: log}
