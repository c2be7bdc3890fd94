# Rig A of the paper (section 4.1): one NiTi wire lifting a 280 g dead weight.
# Every value: {value, unit, source}. "assumption" marks values the sources do not give.
kind: single_wire
description: 21 cm, 200 um NiTi wire under a 280 g dead weight, 0..3 V, still air
wire:
  length: {value: 0.21, unit: m, source: "paper 4.1"}
  diameter: {value: 200.0e-6, unit: m, source: "paper 4.1"}
  density: {value: 6450.0, unit: kg/m3, source: "Dynalloy Flexinol data sheet"}
  specific_heat: {value: 837.0, unit: J/(kg K), source: "Dynalloy (some models use 450)"}
  latent_heat: {value: 24200.0, unit: J/kg, source: "Dynalloy (models use 12 to 24 kJ/kg)"}
  austenite_start: {value: 65.0, unit: degC, source: "paper 4.1, at the applied stress"}
  austenite_finish: {value: 93.0, unit: degC, source: "paper 4.1, at the applied stress"}
  martensite_start: {value: 60.0, unit: degC, source: "assumption: not given; 26 to 30 K hysteresis width below As/Af"}
  martensite_finish: {value: 34.0, unit: degC, source: "assumption: not given; 34 gives a 10.3 s cooling time (38: 9.2 s, below the paper's 10 to 40 s); hysteresis width 32 K"}
  reference_stress: {value: 87.0e+6, unit: Pa, source: "paper 4.1: As/Af are given at the 87 MPa of the load"}
  stress_influence: {value: 7.5e+6, unit: Pa/K, source: "Clausius-Clapeyron 7 to 8 MPa/K, Lagoudas-type calibrations of Flexinol"}
  modulus_austenite: {value: 75.0e+9, unit: Pa, source: "SMA model literature (35 to 79 GPa)"}
  modulus_martensite: {value: 28.0e+9, unit: Pa, source: "SMA model literature (25 to 34 GPa)"}
  max_transformation_strain: {value: 0.04, unit: '1', source: "Dynalloy: 2 to 6 % recoverable, 3 to 5 % for long life; 4 % is rig B's cumulated strain"}
  orientation_stress_start: {value: 0.0, unit: Pa, source: "assumption: orientation grows from zero stress"}
  orientation_stress_finish: {value: 190.0e+6, unit: Pa, source: "assumption: 87 MPa orients 46 %, i.e. 1.8 % strain: the paper's 2 %, 4.2 mm stroke"}
  thermal_expansion: {value: 0.0, unit: 1/K, source: "off: not in the reference model; Dynalloy 6.6e-6 to 11e-6 lengthens the wire before As, a negative gain that deadlocks the controller at start (README)"}
  resistance_martensite: {value: 6.6, unit: ohm, source: "Dynalloy: 31.5 ohm/m for 0.008 in wire, times 21 cm"}
  resistivity_ratio_austenite: {value: 0.9, unit: '1', source: "assumption: measured self-sensing rigs see resistance fall on contraction (Dynalloy lists the opposite order)"}
  lead_resistance: {value: 1.4, unit: ohm, source: "paper's measured 8 ohm at room temperature minus the wire's 6.6 ohm"}
  natural_convection: {value: 63.0, unit: W/(m2 K), source: "Churchill-Chu, horizontal 200 um wire, small excess temperature"}
  natural_convection_slope: {value: 0.314, unit: W/(m2 K2), source: "Churchill-Chu: 63 to 96 W/(m2 K) from 25 to 130 degC"}
  radiation: {value: 3.5, unit: W/(m2 K), source: "linearised radiation, 2 to 5 W/(m2 K)"}
  forced_convection_coefficient: {value: 270.0, unit: W/(m2 K), source: "fit h = c v^n of Churchill-Bernstein: 200/270/365/440/550 at 0.5/1/2/3/5 m/s"}
  forced_convection_exponent: {value: 0.44, unit: '1', source: "same fit"}
load:
  mass: {value: 0.280, unit: kg, source: "paper 4.1 (280 g, 87 MPa)"}
ambient:
  temperature: {value: 25.0, unit: degC, source: "assumption: room temperature (paper: not controlled)"}
  air_speed: {value: 0.0, unit: m/s, source: "paper 4.1: natural convection"}
drive:
  supply_limit: {value: 3.0, unit: V, source: "paper 4.1: 0 to 3 V, about 0.4 A at most"}
sensor:
  noise_std: {value: 2.0e-6, unit: m, source: "assumption: laser triangulation (Waycon LAS-TM-10), a few um; paper: excellent signal-to-noise"}
  resolution: {value: 1.0e-6, unit: m, source: "assumption: 16-bit acquisition of a 10 mm range is 0.15 um; 1 um is conservative"}
  bias: {value: 0.0, unit: m, source: "zeroed at start"}
