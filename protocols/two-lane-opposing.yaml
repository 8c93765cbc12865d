# yaml-language-server: $schema=../docs/schema/protocol.schema.json
# Crossing two lanes of opposing traffic through gap pairs, in the style of Grechkin,
# Chihak, Cremer, Kearney & Plumert (2013, Journal of Experimental Psychology: Human
# Perception and Performance 39(1)): a gap in the near lane (traffic from the left) and
# one in the far lane (traffic from the right) that open together (aligned) or with the
# far lane's gap opening later (rolling), so that a rider who takes the near gap at once
# reaches the far lane as its gap opens. Times are seconds at the conflict points (rear
# of one vehicle to the front of the next), speeds m/s. Lanes are those of
# traffic/two-lane-opposing: near_1, then far_1.
name: two-lane-opposing
description: >-
  One practice crossing through a wide aligned pair, then the four conditions of
  pair (aligned, rolling by 1 s) × gap (4 and 5 s), each target pair hidden among
  1.5 s fillers, in the order of each participant's row of a Williams Latin square
  (balanced for first-order carry-over: four participants see every condition
  after every other once).
start: stopped_at_kerb
end:
  timeout: 30.0                 # s
  on_collision: end_trial
inter_trial_interval: 10.0      # s
measures: [outcome, accepted_gap, start_delay, crossing_time, time_to_spare, min_distance, min_ttc,
           collisions]
stream:
  lanes:
    near_1:
      lag: 2.0
      speed: 11.2               # m/s (25 mph)
      segments:
        - target: {gap: {factor: gap}, filler: 1.5, before: 2, after: 2}
    far_1:                      # no lag: the pair sets it
      speed: 11.2
      segments:
        - target: {gap: {factor: gap}, filler: 1.5, before: 2, after: 2}
  pairs:
    - {factor: pair}
blocks:
  - name: practice
    kind: practice
    stream:
      lanes:
        near_1:
          lag: 2.0
          speed: 11.2
          segments:
            - target: {gap: 7.0, filler: 1.5, before: 1, after: 1}
        far_1:
          speed: 11.2
          segments:
            - target: {gap: 7.0, filler: 1.5, before: 1, after: 1}
      pairs:
        - {kind: aligned, near: near_1, far: far_1}
  - name: test
    kind: test
    factors:
      pair:                     # labels and the pair design each stands for
        aligned: {kind: aligned, near: near_1, far: far_1}
        rolling: {kind: rolling, near: near_1, far: far_1, offset: 1.0}
      gap: [4.0, 5.0]
    order: latin_square         # Williams (1949): the participant's row, by its index
