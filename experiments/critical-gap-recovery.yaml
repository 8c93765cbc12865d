# yaml-language-server: $schema=../docs/schema/experiment.schema.json
# Can a study recover the critical gap? Two synthetic groups whose median critical gaps
# are known (3.0 s and 3.6 s) cross one lane; every test trial opens with one gap of the
# gap set 1.5 to 6.0 s, then more gaps drawn from the same set. Run it with
#   bikesim batch experiments/critical-gap-recovery.yaml --participants 200 --workers 2
# and compare `bikesim analyze` with the truth above.
name: critical-gap-recovery
description: >-
  Two groups of 100 synthetic riders each, log-normal critical gaps of median 3.0 s and
  3.6 s (sigma of the log 0.1), logistic decision noise of scale 0.2 s and mean start
  delays of 0.8 s and 1.2 s, on the gap set 1.5 to 6.0 s in steps of 0.5 s.
seed: 3036
timestep: 0.001                 # s
traffic:
  scenario: traffic/one-lane
  step_length: 0.01             # s
bicycle:
  preset: Hank24in
  bike_mass: 12.0               # kg
  gear_ratio: 2.0               # wheel revolutions per crank revolution
rider:
  critical_gap: 3.3             # s; each group draws its own
  reaction_time: 0.5            # s
  pedal_torque: 60.0            # N m at the cranks
  max_cadence_rpm: 80
population:
  groups:
    - name: tc3.0
      share: 0.5
      critical_gap: {distribution: lognormal, median: 3.0, sigma: 0.1}   # s
      decision_noise: 0.2                                                 # s
      start_delay: 0.8          # s, mean: reaction time plus an exponential wait
    - name: tc3.6
      share: 0.5
      critical_gap: {distribution: lognormal, median: 3.6, sigma: 0.1}
      decision_noise: 0.2
      start_delay: 1.2          # s
protocol:
  name: gap-set-1.5-to-6
  start: stopped_at_kerb
  end:
    timeout: 40.0               # s; above the longest stream the draws allow: the 1.5 s lag,
                                #   five gaps of 6 s and six cars passing at 8 m/s
    on_collision: end_trial
  stream:
    lanes:
      near_1:
        lag: 1.5                # s, too short to take
        speed: 8.0              # m/s
        segments:
          - gaps: [{factor: gap}]
          - background: {distribution: choice, values: [1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0], count: 4}
  blocks:
    - name: test
      kind: test
      factors:
        gap: [1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0]
      repetitions: 1
      order: {kind: random}
output:
  folder: runs
  log_rate_hz: 100
