# yaml-language-server: $schema=../docs/schema/experiment.schema.json
# Gap pairs across two lanes of opposing traffic (protocols/two-lane-opposing.yaml):
# four synthetic participants, one per row of the protocol's Williams square.
name: two-lane-opposing
description: >-
  Grechkin et al. (2013)-style aligned and rolling gap pairs on a two-way street;
  a critical-gap rider of 3.5 s.
seed: 2013
timestep: 0.001                 # s
traffic:
  scenario: traffic/two-lane-opposing
  step_length: 0.01             # s
bicycle:
  preset: Hank24in
  bike_mass: 12.0               # kg
  gear_ratio: 2.0
rider:
  critical_gap: 3.5             # s
  reaction_time: 0.5            # s
  pedal_torque: 60.0            # N m at the cranks
  max_cadence_rpm: 80
participants:                   # mass [kg]
  - {id: P01, group: adult, mass: 68.0}
  - {id: P02, group: adult, mass: 75.0}
  - {id: P03, group: adult, mass: 59.0}
  - {id: P04, group: adult, mass: 82.0}
protocol: protocols/two-lane-opposing.yaml
output:
  folder: runs
  log_rate_hz: 100
