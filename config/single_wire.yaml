# Rig A (one wire under a dead weight), robust profile (docs/controller.md, "Profiles").
# Values shared by several nodes are set once, for every node, under /**; each node's own are
# under /**/<node>, which matches that node in any namespace, so that one graph per actuator
# can run side by side, each in a namespace of its own (docs/nodes.md, "Several actuators"):
#   ros2 run sma_laguerre_control plant --ros-args -r __ns:=/w1 --params-file single_wire.yaml
#   (the same for identifier and controller; then /w2, ...; references on /w1/reference, ...)
# Doubles are written with a decimal point: ROS refuses an integer for a double parameter.
# For the article's Table 1 settings, add config/paper.yaml after this file:
#   --ros-args --params-file single_wire.yaml --params-file paper.yaml
/**:
  ros__parameters:
    # robust (the default: docs/controller.md, "Profiles") or paper (the article literally); the
    # defaults of the controller settings (paper, robust; read-only)
    control_profile: robust
    # sample rate (paper: 1 kHz) (Hz; 1 .. 10000; read-only)
    sample_rate: 1000.0
    # realtime: wall clock; lockstep: simulated time on /clock, one sample at a time (realtime,
    # lockstep; read-only)
    time_mode: realtime         # make demo runs lockstep
    # number of Laguerre filters N (paper: 2 or 5) (1 .. 20; read-only)
    laguerre_order: 5
    # Hp, in model periods (paper: 3, 15, 30 samples) (1 .. 10000; may change while running)
    prediction_horizon: 3
    # model input: voltage, or signed squared voltage (voltage, squared; read-only)
    model_input: voltage
    # Laguerre pole as a time constant tau: a = exp(-model period / tau); 0: use laguerre_pole (s;
    # 0 .. 10000; read-only)
    laguerre_time_constant: 5.0  # from `tune --rig single_wire` (a 3 V step)
    # period of the Laguerre model, identifier and law, a whole number of sample periods; 0: the
    # sample period (s; 0 .. 10; read-only)
    model_period: 0.01          # from `tune --rig single_wire`
    # static gain of the initial model (tune gives it; m/V^2 for the squared model input); 0:
    # initial_weights (m/V; -1 .. 1; read-only)
    static_gain: 0.0014         # from `tune --rig single_wire`: the step's stroke per volt
    # sample guard: lowest physical measurement (rig B: -0.003) (m; -1 .. 1; read-only)
    measurement_min: -0.001     # the rig's physical range
    # sample guard: highest physical measurement (rig B: 0.003) (m; -1 .. 1; read-only)
    measurement_max: 0.006      # the rig's physical range

/**/plant:
  ros__parameters:
    # rig A (single_wire) or rig B (antagonistic), or a rig file path (read-only)
    rig: single_wire            # sim/rigs/single_wire.yaml
    # simulation (the simulated rig) or serial (a board on serial_port, docs/protocol.md)
    # (simulation, serial; read-only)
    backend: simulation
    # seed of the sensor noise (0 .. 2147483647; read-only)
    seed: 0
    # safety: start armed; false: 0 V on every wire until ~/arm is called with true (a real wire
    # must not heat before someone arms it) (read-only)
    armed_at_start: true        # the simulated rig: the demo and the tests run armed

/**/identifier:
  ros__parameters:
    # directional (DF-RLS, the paper) or exponential forgetting (directional, exponential;
    # read-only)
    algorithm: directional      # 'exponential' for the section 4.7 comparison
    # lambda (paper: 0.5 for DF-RLS, 0.99 for exponential) (0.01 .. 1; may change while running)
    forgetting_factor: 0.5      # Table 1
    # DF-RLS dead zone eta on the regressor norm (paper: 1e-3) (0 .. 1000; may change while
    # running)
    dead_zone: 0.001            # Table 1
    # P(0) = p0 I (paper: 1e5) (1e-06 .. 1e+12; read-only)
    initial_covariance: 100000.0  # Table 1

/**/controller:
  ros__parameters:
    # r of eq. 21 (paper: 0, 1e-4, 1e-2) (0 .. 1e+06; may change while running)
    control_weight: 0.0
    # lower command limit (rig B: -3) (V; -48 .. 48; may change while running)
    voltage_min: 0.0
    # upper command limit (V; -48 .. 48; may change while running)
    voltage_max: 3.0
    # lowest accepted reference (m; -1 .. 1; may change while running)
    reference_min: 0.0
    # highest accepted reference (m; -1 .. 1; may change while running)
    reference_max: 0.0055       # the stroke
    # watchdog: wall time without measurements (s; 0.01 .. 60; may change while running)
    measurement_timeout: 0.5

/**/reference_generator:
  ros__parameters:
    # reference profile in sim/references, or a path (read-only)
    profile: variable_steps     # sim/references/variable_steps.yaml

/**/recorder:
  ros__parameters:
    # mcap or sqlite3 (mcap, sqlite3; read-only)
    storage: mcap
