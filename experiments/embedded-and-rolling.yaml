# yaml-language-server: $schema=../docs/schema/experiment.schema.json
# Stream specifications beyond listed gaps, on the two-lane street: target gaps
# embedded in uncrossable filler, background gaps drawn from a distribution,
# per-segment and per-vehicle types and speeds, and two-lane pair designs.
# Times are in seconds at the conflict points, speeds in m/s.
name: embedded-and-rolling
description: >-
  A 5 s target gap hidden among 1.5 s fillers in both lanes, opening together
  (aligned) or with the far lane's gap 1.5 s later (rolling), and background
  traffic drawn per participant and trial.
seed: 20250612
timestep: 0.001
traffic:
  scenario: traffic/two-lane-street
  step_length: 0.01
bicycle:
  preset: Hank24in
  rider_mass: 40.0
  bike_mass: 12.0
  gear_ratio: 2.0
rider:
  critical_gap: 3.5
  reaction_time: 0.6
  pedal_torque: 40.0
  max_cadence_rpm: 80
participants: [P01, P02]
trials:
  # Aligned pair: both 5 s targets open at the same time at their conflict points.
  - lanes:
      near:
        lag: 2.0
        speed: 11.2
        segments:
          - target: {gap: 5.0, filler: 1.5, before: 3, after: 2}
      far:                     # no lag: the pair sets it
        speed: 11.2
        segments:
          - target: {gap: 5.0, filler: 1.5, before: 2, after: 2}
    pairs:
      - {kind: aligned, near: near, far: far}
  # Rolling pair: the far lane's target opens 1.5 s after the near lane's, about
  # when a rider who took the near gap reaches the far lane.
  - lanes:
      near:
        lag: 1.5
        speed: 11.2
        segments:
          - target: {gap: 5.0, filler: 1.5, before: 2, after: 2}
      far:
        speed: 11.2
        vehicle: van
        segments:
          - target: {gap: 5.0, filler: 1.5, before: 3, after: 1}
    pairs:
      - {kind: rolling, near: near, far: far, offset: 1.5}
  # Background traffic drawn from the trial's seed, then an embedded target; the
  # far lane mixes vehicle types and speeds, per segment and per vehicle.
  - lanes:
      near:
        lag: 1.0
        speed: 11.2
        segments:
          - background: {distribution: shifted_exponential, minimum: 1.0, mean: 2.0, count: 4}
          - target: {gap: 6.0, filler: 1.5, before: 1, after: 1}
            vehicle: van
      far:
        lag: 2.5
        speed: 12.0
        gap_definition: front_to_front
        segments:
          - background: {distribution: choice, values: [2.0, 2.5, 3.0], count: 3}
            vehicle: motorcycle
            speed: 13.0
          - gaps: [8.0, 2.5]
        vehicles:              # one entry per vehicle; {} keeps its segment's or the lane's
          - {vehicle: bus, speed: 11.0}
          - {}
          - {}
          - {}
          - {vehicle: truck}
          - {}
output:
  folder: runs
  log_rate_hz: 100
