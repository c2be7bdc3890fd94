# The paper profile: the article's Table 1 settings (a = 0.9 at 1 kHz, c0 = 1e-3, no
# projection). Give it after a rig's file, which it overrides:
#   --ros-args --params-file single_wire.yaml --params-file paper.yaml
# The rig-dependent values of the robust profile are reset to "not set" (0.0), so that the
# paper profile's own defaults apply. In a namespace (one graph per actuator), the same after
# -r __ns:=/w1: /** reaches every node in any namespace.
/**:
  ros__parameters:
    # robust (the default: docs/controller.md, "Profiles") or paper (the article literally); the
    # defaults of the controller settings (paper, robust; read-only)
    control_profile: paper
    # Laguerre pole as a time constant tau: a = exp(-model period / tau); 0: use laguerre_pole (s;
    # 0 .. 10000; read-only)
    laguerre_time_constant: 0.0  # not set: laguerre_pole (0.9)
    # period of the Laguerre model, identifier and law, a whole number of sample periods; 0: the
    # sample period (s; 0 .. 10; read-only)
    model_period: 0.0           # not set: the sample period
    # static gain of the initial model (tune gives it; m/V^2 for the squared model input); 0:
    # initial_weights (m/V; -1 .. 1; read-only)
    static_gain: 0.0            # not set: initial_weights (the paper's c0)
