# The five-finger hand (sim/rigs/hand.yaml): five joints, each an antagonistic pair as rig B
# (paper 4.8), N = 2, Hp = 3, r = 0, in one graph: the identifier and the controller hold every
# joint as arrays, the split and the plant every pair (docs/nodes.md, "A hand").
# Robust profile (docs/controller.md, "Profiles"). What the joints share is set once under /**;
# what differs per joint under the joint's name (index: {static_gain: ...}), as tune prints it.
/**:
  ros__parameters:
    # robust (the default: docs/controller.md, "Profiles") or paper (the article literally); the
    # defaults of the controller settings (paper, robust; read-only)
    control_profile: robust
    # sample rate (paper: 1 kHz) (Hz; 1 .. 10000; read-only)
    sample_rate: 1000.0
    # realtime: wall clock; lockstep: simulated time on /clock, one sample at a time (realtime,
    # lockstep; read-only)
    time_mode: realtime
    # the joints of a rig of several (a hand), in order; empty: one joint, the rig's (the rig file
    # gives them: config/hand.yaml) (read-only)
    joints: [thumb, index, middle, ring, little]  # sim/rigs/hand.yaml, in its order
    # number of Laguerre filters N (paper: 2 or 5) (1 .. 20; read-only)
    laguerre_order: 2           # as rig B
    # Hp, in model periods (paper: 3, 15, 30 samples) (1 .. 10000; may change while running)
    prediction_horizon: 3
    # model input: voltage, or signed squared voltage (voltage, squared; read-only)
    model_input: voltage
    # period of the Laguerre model, identifier and law, a whole number of sample periods; 0: the
    # sample period (s; 0 .. 10; read-only)
    model_period: 0.01          # from `tune --rig hand`
    # sample guard: lowest physical measurement (rig B: -0.003) (m; -1 .. 1; read-only)
    measurement_min: -0.003     # each finger's physical range, as rig B's
    # sample guard: highest physical measurement (rig B: 0.003) (m; -1 .. 1; read-only)
    measurement_max: 0.003      # each finger's physical range, as rig B's
    thumb:                      # from `tune --rig hand`
      laguerre_time_constant: 7.6
      static_gain: 0.00045
    index:
      laguerre_time_constant: 7.8
      static_gain: 0.00063
    middle:
      laguerre_time_constant: 7.7
      static_gain: 0.00059
    ring:
      laguerre_time_constant: 7.8
      static_gain: 0.00059
    little:
      laguerre_time_constant: 7.6
      static_gain: 0.0005

/**/plant:
  ros__parameters:
    # rig A (single_wire) or rig B (antagonistic), or a rig file path (read-only)
    rig: hand                   # sim/rigs/hand.yaml
    # seed of the sensor noise (0 .. 2147483647; read-only)
    seed: 0
    # safety: start armed; false: 0 V on every wire until ~/arm is called with true (a real wire
    # must not heat before someone arms it) (read-only)
    armed_at_start: true        # the simulated hand: the demo and the tests run armed

/**/identifier:
  ros__parameters:
    # directional (DF-RLS, the paper) or exponential forgetting (directional, exponential;
    # read-only)
    algorithm: directional
    # lambda (paper: 0.5 for DF-RLS, 0.99 for exponential) (0.01 .. 1; may change while running)
    forgetting_factor: 0.5
    # DF-RLS dead zone eta on the regressor norm (paper: 1e-3) (0 .. 1000; may change while
    # running)
    dead_zone: 0.001
    # P(0) = p0 I (paper: 1e5) (1e-06 .. 1e+12; read-only)
    initial_covariance: 100000.0

/**/controller:
  ros__parameters:
    # r of eq. 21 (paper: 0, 1e-4, 1e-2) (0 .. 1e+06; may change while running)
    control_weight: 0.0
    # lower command limit (rig B: -3) (V; -48 .. 48; may change while running)
    voltage_min: -3.0           # negative heats the left wire of a finger
    # upper command limit (V; -48 .. 48; may change while running)
    voltage_max: 3.0            # positive heats the right wire
    # lowest accepted reference (m; -1 .. 1; may change while running)
    reference_min: -0.002
    # highest accepted reference (m; -1 .. 1; may change while running)
    reference_max: 0.002
    # watchdog: wall time without measurements (s; 0.01 .. 60; may change while running)
    measurement_timeout: 0.5

/**/antagonistic_split:
  ros__parameters:
    # a hand file (in sim/rigs, or a path): split each of its joints (joint_commands to
    # wire_voltages); empty: one pair (voltage_command) (read-only)
    rig: hand
    # highest voltage sent to either wire (V; 0 .. 48; may change while running)
    voltage_max: 3.0

/**/reference_generator:
  ros__parameters:
    # reference profile in sim/references, or a path (read-only)
    profile: hand_steps         # rig B's variable steps per finger, 6 s apart

/**/recorder:
  ros__parameters:
    # mcap or sqlite3 (mcap, sqlite3; read-only)
    storage: mcap
