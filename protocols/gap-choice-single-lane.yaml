# yaml-language-server: $schema=../docs/schema/protocol.schema.json
# Gap choice on one lane of traffic from the rider's left, in the style of Plumert,
# Kearney & Cremer (2004, Child Development 75(4)): in every test trial one gap of the
# gap set 1.5 to 5.0 s comes first, then more gaps drawn from the same set, and the
# rider takes the gap it judges long enough. The Hank simulator's papers report that
# riders chose the 3.5 s gap on average, so a synthetic rider with a critical gap of
# 3.5 s should let the shorter gaps go and take 3.5 s and longer.
# Times are seconds at the conflict point (rear of one vehicle to the front of the
# next), speeds m/s, heights m, ages years. Lanes are those of traffic/one-lane.
name: gap-choice-single-lane
description: >-
  One lane from the left at 8 m/s (29 km/h, the street's limit is 30 km/h); a
  practice block of two easy crossings, then a test block in which each gap of
  1.5, 2.0, ..., 5.0 s comes first twice, in a random order per participant in
  which the same gap size is never within three trials of itself.
start: stopped_at_kerb          # each trial starts with the rider stopped at the kerb
end:
  timeout: 25.0                 # s without crossing: outcome timeout
  on_collision: end_trial       # a collision ends the trial (outcome collision)
inter_trial_interval: 5.0       # s between trials on a rig
measures: [outcome, accepted_gap, start_delay, crossing_time, time_to_spare, min_distance, min_ttc]
# The bicycle by the rider's height, as the Hank simulator offers a 20, 24 or 26-inch
# bicycle (Powell, Stroh & Thomas); the thresholds here are illustrative.
bicycle_by_participant:
  - {max_height: 1.45, preset: Hank20in, lateral_preset: Meijaard2007Scaled20in}
  - {max_height: 1.65, preset: Hank24in, lateral_preset: Meijaard2007Scaled24in}
  - {preset: Hank26in, lateral_preset: Meijaard2007Scaled26in}
# The test trials' stream: the condition's gap first, then three gaps drawn from the
# gap set for each participant and trial (a lag of 1.5 s is too short to take).
stream:
  lanes:
    near_1:
      lag: 1.5
      speed: 8.0
      segments:
        - gaps: [{factor: gap}]
        - background: {distribution: choice, values: [1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0], count: 3}
blocks:
  - name: practice
    kind: practice
    repetitions: 2
    stream:                     # one long gap after two short ones
      lanes:
        near_1:
          lag: 1.5
          speed: 8.0
          segments:
            - target: {gap: 6.0, filler: 1.5, before: 2, after: 1}
  - name: test
    kind: test
    factors:
      gap: [1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0]
    repetitions: 2
    order:
      kind: random
      constraints:
        - {factor: gap, min_distance: 3}
