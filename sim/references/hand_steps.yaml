# The hand's protocol: each finger follows rig B's variable steps (the paper-style protocol,
# scaled by 0.5 and shifted by -0.95 mm so that both wires of a pair work, as
# config/antagonistic.yaml does), starting 6 s after the finger before it, so that the joints
# step at times of their own and a step of one finger falls in another's settling.
kind: joints_reference
description: five fingers, rig B's variable steps each, 6 s apart
source: "paper 4.2 (a variable step signal) and 4.8 (rig B); scale, offset, delays: assumption"
joints:
  thumb: {profile: variable_steps, scale: 0.5, offset: -0.95e-3, delay: 0.0}
  index: {profile: variable_steps, scale: 0.5, offset: -0.95e-3, delay: 6.0}
  middle: {profile: variable_steps, scale: 0.5, offset: -0.95e-3, delay: 12.0}
  ring: {profile: variable_steps, scale: 0.5, offset: -0.95e-3, delay: 18.0}
  little: {profile: variable_steps, scale: 0.5, offset: -0.95e-3, delay: 24.0}
