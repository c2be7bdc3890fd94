# The hand's protocol: each finger follows rig B's variable steps (the paper-style protocol,
# scaled by 0.5 and shifted by -0.95 mm so that both wires of a pair work, as
# config/antagonistic.yaml does), 3 s after the finger before it, so that the joints step at
# times of their own and a step of one finger falls in another's settling. Each finger rests at
# the first level until its start (no step of its own there), and the protocol is the 240 s of
# the one-joint protocol: the little finger's last step lasts 18 s.
kind: joints_reference
description: five fingers, rig B's variable steps each, 3 s apart, 240 s
source: "paper 4.2 (a variable step signal) and 4.8 (rig B); scale, offset, delays: assumption"
duration: 240.0
joints:
  thumb: {profile: variable_steps, scale: 0.5, offset: -0.95e-3, delay: 0.0}
  index: {profile: variable_steps, scale: 0.5, offset: -0.95e-3, delay: 3.0}
  middle: {profile: variable_steps, scale: 0.5, offset: -0.95e-3, delay: 6.0}
  ring: {profile: variable_steps, scale: 0.5, offset: -0.95e-3, delay: 9.0}
  little: {profile: variable_steps, scale: 0.5, offset: -0.95e-3, delay: 12.0}
