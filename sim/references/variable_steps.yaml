# The paper-style variable step protocol (paper 4.2): one step signal for every test, up and
# down, of several sizes, so that the hysteresis runs through major and minor loops; each step
# lasts 30 s so that it can settle (the paper's settling times are 5 to 23 s).
kind: reference
description: eight steps of 30 s between 0.8 and 3.5 mm (rig A's stroke is 4.3 mm)
source: "paper 4.2 (a unique variable step signal, major and minor loops); levels: assumption"
profile: steps
step_duration: 30.0
levels: [2.0e-3, 1.0e-3, 3.0e-3, 1.5e-3, 3.5e-3, 2.5e-3, 0.8e-3, 2.2e-3]
