# A logarithmic chirp for the frequency-response sweep (issue 12): the frequency response
# between the slowest sine run and the fastest in one run. Each octave takes the same time (T
# ln 2 / ln 20 = 139 s); the lowest octave holds 2 cycles only, so the sine runs carry the low
# end. 600 s: a first-order lag with its corner at 0.1 Hz is read from it within 0.7 % in
# ratio and 0.2 deg in phase, one point per cycle (test/test_frequency.py).
kind: reference
description: a logarithmic chirp from 0.01 to 0.2 Hz over 600 s, 1 mm around 2 mm
source: "assumption: the sine profile's amplitude and offset (sine.yaml, inside rig A's 4.3 mm
  stroke), swept over issue 12's band of 0.01 to 0.2 Hz"
profile: chirp
amplitude: 1.0e-3
offset: 2.0e-3
start_frequency: 0.01
end_frequency: 0.2
sweep_duration: 600.0
