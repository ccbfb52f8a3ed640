name: identify
description: >
  Parameter identification from the significance metric alone (fpijax identify). The exact
  plant is the paper preset (m2 = 1 kg, kc = 100 N/m); the controller's model starts 30 %
  off in both m2 and kc. Adam on ln p, minimising the mean of sigma_d^2 over a 1 s run,
  recovers m2, which is significant; kc, which never acts while spring 1 stays stretched
  (the biased operation), barely moves, and the output says it is not identifiable from
  this control situation.
model: {m2: 1.3, kc: 130.0}
simulation: {t_end: 1.0}
identify:
  params: [model.m2, model.kc]
  loss: sigma_d          # mean sigma_d^2 over the run
  optimizer: adam        # on ln p
  steps: 150
  learning_rate: 0.05
