name: duffing_m_k3
description: >
  Duffing oscillator, a 2-D map: the exact plant's mass m against its cubic stiffness k3.
  The low-significance valley runs along k3 = 10 N/m^3 (the model's value): a k3 error of
  1 N/m^3 (10 %) costs 0.010 rad, as much as doubling m. Masses below 0.25 kg overflow for
  every k3 (circled).
plant: {type: duffing}
sweep:
  plant.m: {start: 0.2, stop: 5.0, num: 21, scale: log}   # 1 kg is row 10
  plant.k3: {start: 0.0, stop: 30.0, num: 31}             # 10 N/m^3 is column 10
