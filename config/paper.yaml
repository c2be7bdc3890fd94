# The paper profile: the article's Table 1 settings (a = 0.9 at 1 kHz, c0 = 1e-3, no
# projection). Give it after a rig's file, which it overrides:
#   --ros-args --params-file single_wire.yaml --params-file paper.yaml
# The rig-dependent values of the robust profile are reset to "not set" (0.0), so that the
# paper profile's own defaults apply.
/**:
  ros__parameters:
    control_profile: paper
    laguerre_time_constant: 0.0   # use laguerre_pole (0.9)
    model_period: 0.0             # the sample period
    static_gain: 0.0              # use initial_weights (the paper's c0)
