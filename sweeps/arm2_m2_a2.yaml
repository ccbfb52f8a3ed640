name: arm2_m2_a2
description: >
  Two-link arm, a 2-D map: the exact plant's second mass m2 against its second link length
  a2. The valley bends (a heavier m2 is partly mistaken for a shorter a2), but no other
  point comes near the model's: the best a2 for m2 = 1.38 kg still reads 0.037 rad.
  A heavy, long second link diverges (red crosses; 35 points, 2 of them at the shortest
  a2); a short one, or m2 <= 0.235 kg, overflows (circled, 103 more points).
plant: {type: arm2}
sweep:
  plant.m2: {start: 0.2, stop: 5.0, num: 21, scale: log}   # 1 kg is row 10
  plant.a2: {start: 0.4, stop: 2.5, num: 21, scale: log}   # 1 m is column 10
