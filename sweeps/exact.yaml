name: exact
description: >
  The paper's §4.1.1: the approximate model equals the exact plant, with the adaptive
  controller. Its significance metrics are the floor that the discretisation of the control
  cycle leaves; only values well above it speak of parameter errors.
# Every key not written here takes SPEC.md's `paper` preset default.
controller:
  adaptive: true
