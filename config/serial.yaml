# The serial backend: rig A's wire driven by a board (firmware/) or by the emulator
# (sma-emulator). Give it after the rig's file, which it overrides:
#   --ros-args --params-file single_wire.yaml --params-file serial.yaml
# The calibration below is the emulator's and the shipped firmware's defaults (10-bit ADC,
# 10 um per count from -1 mm, 5 V and 1 A full scale, a 4 V supply): measure a real board's
# (docs/hardware.md) and write them here. /**/plant is the plant in any namespace: with one
# board per actuator, give each plant (-r __ns:=/w1, /w2, ...) a file of its own after this
# one, with its serial_port and calibration under /**/plant.
/**:
  ros__parameters:
    # sample guard: bit-identical measurements for this long while the input moves are a stuck
    # sensor (0: off) (s; 0 .. 3600; read-only)
    stuck_time: 2.0             # the shipped board's 10-bit reading of a wire at rest is bit-identical for the 1.5 s that 3 V takes to move it
/**/plant:
  ros__parameters:
    # simulation (the simulated rig) or serial (a board on serial_port, docs/protocol.md)
    # (simulation, serial; read-only)
    backend: serial
    # serial: the board's port (or the emulator's pty or link) (read-only)
    serial_port: /tmp/sma_tty   # sma-emulator --link /tmp/sma_tty; a board: /dev/ttyACM0
    # safety: start armed; false: 0 V on every wire until ~/arm is called with true (a real wire
    # must not heat before someone arms it) (read-only)
    armed_at_start: false       # a real wire: arm with ~/arm once someone watches it
    # serial: position sensor scale (m/count; 1e-09 .. 1; read-only)
    position_per_count: 1.0e-05
    # serial: position at 0 counts (m; -1 .. 1; read-only)
    position_offset: -0.001
    # serial: wire voltage scale (V/count; 1e-09 .. 10; read-only)
    voltage_per_count: 0.004887585532746823  # 5 V / 1023
    # serial: wire current scale (A/count; 1e-09 .. 10; read-only)
    current_per_count: 0.0009775171065493646  # 1 A / 1023
    # serial: the voltage across a wire at duty 100 % (V; 0.1 .. 48; read-only)
    supply_voltage: 4.0
