# yaml-language-server: $schema=../docs/schema/experiment.schema.json
# The demo on a motorcycle (Arioui et al. 2010): a synthetic motorcyclist waits at the
# kerb in first gear, clutch pulled, takes the first gap it judges long enough, slips the
# clutch to launch and cruises across, balancing along its path with the eq. 41 lean
# rider. Gaps are rear-to-front times at the conflict point, in seconds.
name: demo-motorcycle
description: >-
  Gap choice from rest on a motorcycle on a two-lane street: streams at
  25 mph (11.2 m/s) and 35 mph (15.6 m/s) with gaps from 1.5 to 8 s.
seed: 20101243
timestep: 0.001            # s, the master's base step
traffic:
  scenario: traffic/two-lane-street
  step_length: 0.01        # s, SUMO's step
motorcycle:
  longitudinal_preset: YamahaRD125   # eq. 36: engine map, clutch, five gears, tyres, brakes
  lateral_preset: Sharp1971          # eq. 37: Sharp's (1971) standard machine and rider
  large_lean: true
  width: 0.8               # m, about the handlebar span; the length is R_r + wheelbase + R_f
rider:
  model: motorcycle_critical_gap
  critical_gap: 4.5        # s
  reaction_time: 0.8       # s, from the gap opening to letting the clutch out
  cruise_speed: 6.0        # m/s (22 km/h), in first gear
  steer_noise: 1.0         # N m, the rider's unsteadiness while balancing
participants: [P01, P02]
trials:
  - lanes:
      near: {lag: 2.0, gaps: [1.5, 2.5, 5.0, 2.0], speed: 11.2}
      far: {lag: 4.0, gaps: [2.0, 7.0, 3.0], speed: 11.2}
  - lanes:
      near: {lag: 1.5, gaps: [2.0, 3.0, 6.0, 1.5], speed: 15.6, vehicle: van}
      far: {lag: 3.0, gaps: [1.5, 8.0], speed: 15.6}
  - lanes:
      near: {lag: 1.0, gaps: [3.0, 3.5, 5.5], speed: 11.2}
      far: {lag: 2.0, gaps: [2.5, 2.5, 2.5, 7.0], speed: 11.2, vehicle: truck}
output:
  folder: runs
  log_rate_hz: 100
