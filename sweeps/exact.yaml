name: exact
description: >
  The paper's §4.1.1: the approximate model equals the exact plant. `fpijax run` simulates
  the adaptive controller (its traces include the free motion, Q = 0); `fpijax sweep`
  compares the adaptive and the non-adaptive controller. Their metrics are the floor that
  the discretisation of the control cycle leaves: only values well above it speak of
  parameter errors.
# Every key not written here takes the two_mass plant's default (fpijax keys).
controller:
  adaptive: true
sweep:
  controller.adaptive: {values: [false, true]}
