# yaml-language-server: $schema=../docs/schema/experiment.schema.json
# Gap choice on one lane (protocols/gap-choice-single-lane.yaml) with three synthetic
# participants of different sizes: the protocol gives each the bicycle its height
# calls for, and each one's mass is its rider mass.
name: gap-choice-single-lane
description: >-
  Plumert et al. (2004)-style gap choice on a one-way street, one lane from the
  left; a critical-gap rider of 3.5 s, the gap the Hank simulator's riders chose
  on average.
seed: 2004
timestep: 0.001                 # s
traffic:
  scenario: traffic/one-lane
  step_length: 0.01             # s
bicycle:                        # the preset comes from the protocol's bicycle_by_participant
  bike_mass: 12.0               # kg
  gear_ratio: 2.0               # wheel revolutions per crank revolution
rider:
  critical_gap: 3.5             # s
  reaction_time: 0.5            # s
  pedal_torque: 60.0            # N m at the cranks
  max_cadence_rpm: 80
participants:                   # age [years], height [m], mass [kg]
  - {id: P01, group: child, age: 10.5, height: 1.42, mass: 34.0}
  - {id: P02, group: child, age: 12.5, height: 1.56, mass: 45.0}
  - {id: P03, group: adult, age: 27.0, height: 1.78, mass: 72.0}
protocol: protocols/gap-choice-single-lane.yaml
output:
  folder: runs
  log_rate_hz: 100
