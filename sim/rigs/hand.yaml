# A five-finger hand: each finger an antagonistic pair of 200 um NiTi wires as rig B (paper 4.8),
# one joint per finger, one air and one supply for the hand (scenario/hands.py, docs/rigs.md).
# Every value: {value, unit, source}; a finger's values not given here are rig B's
# (sim/rigs/antagonistic.yaml), with their sources. "assumption" marks values no source gives.
#
# The paper has no hand: the fingers' geometry is assumed for a small robot hand with its
# actuators along the palm and the forearm, as tendon-driven SMA hands have them (wire lengths
# 0.12 to 0.25 m). What differs from finger to finger, and why:
# - the wire length: the path of each finger's tendon (the middle finger's the longest, the
#   little finger's and the thumb's the shortest); the wire's resistance is Dynalloy's
#   31.5 ohm/m for 0.008 in wire times that length;
# - the leads: each wire has a series resistor on the driver board that brings it to the paper's
#   8 ohm at room temperature, so that 3 V drives about the paper's 0.4 A on every finger.
#   Without it a short wire overheats at 3 V (0.13 m on rig B's 1.4 ohm leads: 0.60 A and
#   168 degC, beyond 130 degC) and a long one hardly transforms (0.25 m: 0.34 A, 88 degC,
#   strokes of 0.74 and 0.57 mm);
# - the centring spring and its rest offset: each finger's return spring;
# - the sensor: magnetic linear encoders on the thumb and the index, Hall sensors on the others.
kind: hand
description: five fingers, each two 200 um NiTi wires of 0.13 to 0.24 m and a return spring
ambient:
  temperature: {value: 25.0, unit: degC, source: "assumption: room temperature, as rigs A and B"}
  air_speed: {value: 0.0, unit: m/s, source: "natural convection, as rigs A and B"}
drive:
  supply_limit: {value: 3.0, unit: V, source: "paper 4.1 and 4.8: 0 to 3 V per wire; one supply for the hand"}
joints:
  - name: thumb
    kind: antagonistic
    description: short wires in the palm, the stiffest return spring (the thumb opposes the others)
    base: antagonistic
    overrides:
      wire:
        length: {value: 0.16, unit: m, source: "assumption: the thumb's actuators in the palm, a short tendon path"}
        resistance_martensite: {value: 5.04, unit: ohm, source: "Dynalloy: 31.5 ohm/m for 0.008 in wire, times 16 cm"}
        lead_resistance: {value: 2.96, unit: ohm, source: "assumption: leads and a series resistor to the paper's 8 ohm at room temperature (0.4 A at 3 V)"}
      mechanics:
        spring_stiffness: {value: 3000.0, unit: N/m, source: "assumption: as rig B; the thumb holds against the other fingers"}
        spring_rest_position: {value: 0.2e-3, unit: m, source: "assumption: a smaller offset of the centring than rig B's 0.3 mm"}
      sensor:
        noise_std: {value: 1.0e-6, unit: m, source: "assumption: a magnetic linear encoder (ams AS5311), about 2 steps of noise"}
        resolution: {value: 0.488e-6, unit: m, source: "ams AS5311 data sheet: 12 bits over a 2.0 mm pole pair, 488 nm per step"}
  - name: index
    kind: antagonistic
    description: long wires along the forearm, a softer spring
    base: antagonistic
    overrides:
      wire:
        length: {value: 0.22, unit: m, source: "assumption: along the palm and the forearm, about rig B's 21 cm"}
        resistance_martensite: {value: 6.93, unit: ohm, source: "Dynalloy: 31.5 ohm/m for 0.008 in wire, times 22 cm"}
        lead_resistance: {value: 1.07, unit: ohm, source: "assumption: leads and a series resistor to the paper's 8 ohm at room temperature (0.4 A at 3 V)"}
      mechanics:
        spring_stiffness: {value: 2500.0, unit: N/m, source: "assumption: a softer return spring than rig B's 3000 N/m"}
      sensor:
        noise_std: {value: 1.0e-6, unit: m, source: "assumption: a magnetic linear encoder (ams AS5311), about 2 steps of noise"}
        resolution: {value: 0.488e-6, unit: m, source: "ams AS5311 data sheet: 12 bits over a 2.0 mm pole pair, 488 nm per step"}
  - name: middle
    kind: antagonistic
    description: the longest wires, rig B's spring
    base: antagonistic
    overrides:
      wire:
        length: {value: 0.24, unit: m, source: "assumption: the longest finger, the longest tendon path"}
        resistance_martensite: {value: 7.56, unit: ohm, source: "Dynalloy: 31.5 ohm/m for 0.008 in wire, times 24 cm"}
        lead_resistance: {value: 0.44, unit: ohm, source: "assumption: short leads, no series resistor: the paper's 8 ohm at room temperature (0.4 A at 3 V)"}
      sensor:
        noise_std: {value: 4.0e-6, unit: m, source: "assumption: a linear Hall sensor and a magnet on the slider, twice rig B's laser"}
        resolution: {value: 1.95e-6, unit: m, source: "assumption: a 12-bit converter over an 8 mm range"}
  - name: ring
    kind: antagonistic
    description: wires a little shorter than the middle finger's, a softer spring
    base: antagonistic
    overrides:
      wire:
        length: {value: 0.20, unit: m, source: "assumption: a little shorter than the middle finger's path"}
        resistance_martensite: {value: 6.3, unit: ohm, source: "Dynalloy: 31.5 ohm/m for 0.008 in wire, times 20 cm"}
        lead_resistance: {value: 1.7, unit: ohm, source: "assumption: leads and a series resistor to the paper's 8 ohm at room temperature (0.4 A at 3 V)"}
      mechanics:
        spring_stiffness: {value: 2500.0, unit: N/m, source: "assumption: a softer return spring than rig B's 3000 N/m"}
        spring_rest_position: {value: 0.25e-3, unit: m, source: "assumption: an offset of the centring a little smaller than rig B's"}
      sensor:
        noise_std: {value: 4.0e-6, unit: m, source: "assumption: a linear Hall sensor and a magnet on the slider, twice rig B's laser"}
        resolution: {value: 1.95e-6, unit: m, source: "assumption: a 12-bit converter over an 8 mm range"}
  - name: little
    kind: antagonistic
    description: the shortest wires and the softest spring
    base: antagonistic
    overrides:
      wire:
        length: {value: 0.13, unit: m, source: "assumption: the smallest finger, its actuators in the palm"}
        resistance_martensite: {value: 4.095, unit: ohm, source: "Dynalloy: 31.5 ohm/m for 0.008 in wire, times 13 cm"}
        lead_resistance: {value: 3.905, unit: ohm, source: "assumption: leads and a series resistor to the paper's 8 ohm at room temperature (0.4 A at 3 V)"}
      mechanics:
        spring_stiffness: {value: 1800.0, unit: N/m, source: "assumption: the softest return spring, so that the short wires still stroke about 1.5 mm"}
        spring_rest_position: {value: 0.15e-3, unit: m, source: "assumption: half rig B's offset of the centring"}
      sensor:
        noise_std: {value: 4.0e-6, unit: m, source: "assumption: a linear Hall sensor and a magnet on the slider, twice rig B's laser"}
        resolution: {value: 1.95e-6, unit: m, source: "assumption: a 12-bit converter over an 8 mm range"}
