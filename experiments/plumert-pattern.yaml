# yaml-language-server: $schema=../docs/schema/experiment.schema.json
# The pattern Plumert, Kearney & Cremer (2004) report from the Hank simulator, as
# synthetic populations: 10-year-olds, 12-year-olds and adults choose the same gaps (the
# 3.5 s gap on average) but the children start later relative to the lead vehicle, so
# they are left less time to spare (1.13 s, 1.49 s and 1.98 s in the study, as Powell,
# Stroh & Thomas report it). The groups' start delays, strengths and sizes below are
# illustrative, not the study's: each group's pedal torque grows with its riders' mass
# and bicycle, so that the groups cross about equally fast once moving. Run it with
#   bikesim batch experiments/plumert-pattern.yaml --participants 60 --workers 2
#   bikesim analyze runs/plumert-pattern-batch/results.parquet
name: plumert-pattern
description: >-
  Gap choice on one lane (protocols/gap-choice-single-lane.yaml) by three synthetic
  age groups with the same critical gap and later starts for younger riders.
seed: 1243
timestep: 0.001                 # s
traffic:
  scenario: traffic/one-lane
  step_length: 0.01             # s
bicycle:                        # the preset comes from the protocol's bicycle_by_participant
  bike_mass: 12.0               # kg
  gear_ratio: 2.0               # wheel revolutions per crank revolution
rider:
  critical_gap: 3.5             # s
  reaction_time: 0.5            # s, the least delay from a gap opening to pushing off
  pedal_torque: 60.0            # N m at the cranks
  max_cadence_rpm: 80
protocol: protocols/gap-choice-single-lane.yaml
participants:                   # for `bikesim run`; a batch draws its own from the population
  - {id: P01, group: adult, age: 27.0, height: 1.78, mass: 72.0}
population:
  groups:
    - name: age10
      count: 20
      age: 10.5                                                              # years
      height: {distribution: normal, mean: 1.42, sd: 0.05, low: 1.25, high: 1.60}   # m
      mass: {distribution: normal, mean: 35, sd: 5, low: 25, high: 55}       # kg
      critical_gap: {distribution: lognormal, median: 3.5, sigma: 0.08}      # s
      decision_noise: 0.15                                                   # s
      reaction_time: 0.9                                                     # s
      start_delay: {distribution: normal, mean: 1.3, sd: 0.15, low: 0.9}     # s
      pedal_torque: {distribution: normal, mean: 42, sd: 5, low: 25}         # N m
    - name: age12
      count: 20
      age: 12.5
      height: {distribution: normal, mean: 1.55, sd: 0.06, low: 1.35, high: 1.75}
      mass: {distribution: normal, mean: 45, sd: 6, low: 30, high: 70}
      critical_gap: {distribution: lognormal, median: 3.5, sigma: 0.08}
      decision_noise: 0.15
      reaction_time: 0.7
      start_delay: {distribution: normal, mean: 1.0, sd: 0.15, low: 0.7}
      pedal_torque: {distribution: normal, mean: 55, sd: 6, low: 30}
    - name: adult
      count: 20
      age: 27
      height: {distribution: normal, mean: 1.75, sd: 0.08, low: 1.55, high: 2.0}
      mass: {distribution: normal, mean: 72, sd: 10, low: 50, high: 110}
      critical_gap: {distribution: lognormal, median: 3.5, sigma: 0.08}
      decision_noise: 0.15
      reaction_time: 0.5
      start_delay: {distribution: normal, mean: 0.7, sd: 0.1, low: 0.5}
      pedal_torque: {distribution: normal, mean: 85, sd: 10, low: 50}
output:
  folder: runs
  log_rate_hz: 100
