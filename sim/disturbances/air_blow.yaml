# Air blown at the wire (paper 4.6, Figs. 9-10): the controller saturates at 3 V while the
# breeze lasts. 0.15 m/s gives h of about 132 W/(m2 K): 3 V then reaches 2.5 of the 4.1 mm
# stroke (this model stops transforming at 3 V near 0.3 m/s, h of about 165).
kind: disturbances
description: a breeze of 0.15 m/s on the wire for 20 s
source: "paper 4.6 (timing as in Figs. 9-10); air speed: assumption within the controllable range"
events:
  - {start: 130.0, end: 150.0, air_speed: 0.15}
