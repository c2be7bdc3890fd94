kind: wire_resistance_calibration
description: wire resistance R = V / I - R_lead (ohm) -> displacement (m), d = sum
  c_k (R - resistance_high)^k, clipped to the range
coefficients:
  value:
  - 3.920028016346096e-06
  - -0.004573327280923153
  - 0.00019922779003320802
  unit: m/ohm^k, k = 0, 1, ...
resistance_low:
  value: 5.701874735694146
  unit: ohm
resistance_high:
  value: 6.5996721554081885
  unit: ohm
lead_resistance:
  value: 1.4
  unit: ohm
window:
  value: 0.1
  unit: s
sample_period:
  value: 0.001
  unit: s
residual_heating:
  value: 5.126429098106504e-05
  unit: m
residual_cooling:
  value: 5.225377795203497e-05
  unit: m
source:
  rig: single_wire
  made_by: sma_laguerre_control.experiments.self_sensing.calibrate
  sweep: 2 open-loop triangles 0.3 V -> 3 V -> 0.3 V, 40 s each way, at 1000 Hz; the
    first rise left out
  noise: Gaussian, std 0.01 x reading on V and on I, seed 0
  fit: least squares, polynomial of degree 2, one branch
