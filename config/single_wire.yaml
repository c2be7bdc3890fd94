# Rig A (one wire under a dead weight), robust profile (README, "Profiles").
# Values shared by several nodes are set once, for every node, under /**.
# Doubles are written with a decimal point: ROS refuses an integer for a double parameter.
# For the article's Table 1 settings, add config/paper.yaml after this file:
#   --ros-args --params-file single_wire.yaml --params-file paper.yaml
/**:
  ros__parameters:
    control_profile: robust     # 'robust' or 'paper'
    sample_rate: 1000.0         # Hz (paper: 1 kHz)
    time_mode: realtime         # 'realtime' or 'lockstep' (make demo uses lockstep)
    laguerre_order: 5           # N
    prediction_horizon: 3       # Hp, model periods
    model_input: voltage        # 'voltage' or 'squared'
    # Rig-dependent, from `tune --rig single_wire` (an open-loop 3 V step of the rig):
    laguerre_time_constant: 5.0   # s: dead time + time constant of the step
    model_period: 0.01            # s
    static_gain: 0.0014           # m/V: the step's stroke per volt
    # Sample guard (identifier and controller alike): the rig's physical range, m.
    measurement_min: -0.001
    measurement_max: 0.006

plant:
  ros__parameters:
    rig: single_wire            # sim/rigs/single_wire.yaml
    backend: simulation
    seed: 0

identifier:
  ros__parameters:
    algorithm: directional      # DF-RLS; 'exponential' for the section 4.7 comparison
    forgetting_factor: 0.5      # lambda (Table 1)
    dead_zone: 0.001            # eta (Table 1)
    initial_covariance: 100000.0  # P(0) = 1e5 I (Table 1)

controller:
  ros__parameters:
    control_weight: 0.0         # r
    voltage_min: 0.0            # V
    voltage_max: 3.0            # V
    reference_min: 0.0          # m
    reference_max: 0.0055       # m: the stroke
    measurement_timeout: 0.5    # s

reference_generator:
  ros__parameters:
    profile: variable_steps     # sim/references/variable_steps.yaml

recorder:
  ros__parameters:
    storage: mcap
