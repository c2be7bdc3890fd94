"""
The command-line tools, one module each.

Every one is a console script ``sma-<name>`` and a ``ros2 run sma_laguerre_control <name>``
executable (setup.py, EXECUTABLES).

``demo`` (the graph on a rig, analysed), ``analyze`` (a bag's criteria and plots),
``reindex`` (recover a bag), ``sweep`` (the paper's experiments, docs/results.md),
``tune`` (Laguerre settings from a step), ``characterize`` (the rigs open loop),
``offline_loop`` (the closed loop without ROS). ``common`` holds what they share: one-line
refusals with exit code 2.
"""
