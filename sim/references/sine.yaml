kind: reference
description: a slow sine around mid-stroke
source: "assumption: a tracking test, 1 mm around 2 mm with a 20 s period"
profile: sine
amplitude: 1.0e-3
offset: 2.0e-3
period: 20.0
