# Rig B (antagonistic pair, paper 4.8): N = 2, Hp = 3, r = 0, a signed command split by sign.
# Robust profile (README, "Profiles"). For the article's settings, add config/paper.yaml after
# this file: --ros-args --params-file antagonistic.yaml --params-file paper.yaml
/**:
  ros__parameters:
    control_profile: robust
    sample_rate: 1000.0
    time_mode: realtime
    laguerre_order: 2           # the paper's Fig. 14 uses a second-order filter
    prediction_horizon: 3       # model periods
    model_input: voltage
    # Rig-dependent, from `tune --rig antagonistic` (an open-loop 3 V step on the right wire):
    laguerre_time_constant: 7.7   # s
    model_period: 0.01            # s
    static_gain: 0.00054          # m/V
    # Sample guard (identifier and controller alike): the rig's physical range, m.
    measurement_min: -0.003
    measurement_max: 0.003

plant:
  ros__parameters:
    rig: antagonistic           # sim/rigs/antagonistic.yaml
    backend: simulation
    seed: 0

identifier:
  ros__parameters:
    algorithm: directional
    forgetting_factor: 0.5
    dead_zone: 0.001
    initial_covariance: 100000.0

controller:
  ros__parameters:
    control_weight: 0.0
    voltage_min: -3.0           # V: negative heats the left wire
    voltage_max: 3.0            # V: positive heats the right wire
    reference_min: -0.002       # m
    reference_max: 0.002        # m
    measurement_timeout: 0.5

antagonistic_split:
  ros__parameters:
    voltage_max: 3.0

reference_generator:
  ros__parameters:
    profile: variable_steps     # scaled and shifted so that both wires work (paper 4.8)
    scale: 0.5
    offset: -0.00095

recorder:
  ros__parameters:
    storage: mcap
