# yaml-language-server: $schema=../docs/schema/experiment.schema.json
# Gap acceptance from rest on a motorcycle (protocols/motorcycle-lane-change.yaml): two
# synthetic motorcyclists, one per row of the protocol's Latin square over its blocks;
# each one's mass is its rider mass.
name: motorcycle-lane-change
description: >-
  Slow and fast traffic blocks, counterbalanced, on the two-lane street; a
  critical-gap motorcyclist of 4.5 s (Arioui et al. 2010 motorcycle).
seed: 2010
timestep: 0.001                 # s
traffic:
  scenario: traffic/two-lane-street
  step_length: 0.01             # s
motorcycle:
  longitudinal_preset: YamahaRD125
  lateral_preset: Sharp1971
  large_lean: true
  width: 0.8                    # m
rider:
  model: motorcycle_critical_gap
  critical_gap: 4.5             # s
  reaction_time: 0.8            # s, from the gap opening to letting the clutch out
  cruise_speed: 6.0             # m/s, in first gear
  steer_noise: 1.0              # N m
participants:                   # mass [kg]
  - {id: P01, group: novice, mass: 70.0}
  - {id: P02, group: experienced, mass: 84.0}
protocol: protocols/motorcycle-lane-change.yaml
output:
  folder: runs
  log_rate_hz: 100
