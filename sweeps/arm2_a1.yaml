name: arm2_a1
description: >
  Two-link arm: the exact plant's first link length a1 against the model's 1 m. The most
  sensitive geometry: 7 % off already reads 0.035 rad, and sigma_d max passes 1 rad from
  2.8 m. Below 0.54 m every point overflows (circled) and two diverge; from 3.48 m the
  loop diverges (red crosses).
plant: {type: arm2}
sweep:
  plant.a1: {start: 0.25, stop: 4.0, num: 41, scale: log}   # 1 m is point 20
