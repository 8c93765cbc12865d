# yaml-language-server: $schema=../docs/schema/protocol.schema.json
# Gap acceptance from rest on the motorcycle platform (the motorcycle of Arioui et al.
# 2010, experiments/demo-motorcycle.yaml): the rider waits at the kerb in first gear and
# changes from the kerb across both lanes of the street through a pair of gaps that
# open together. bikesim's motorcyclist rides the straight crossing path only, so the
# lane change here is that crossing; a merge into a lane along the traffic is not
# modelled. Traffic speed is blocked (slow and fast blocks, in the order of each
# participant's row of a Latin square over the two blocks), the gap varies within a
# block. Times are seconds at the conflict points, speeds m/s; lanes are those of
# traffic/two-lane-street: near, then far.
name: motorcycle-lane-change
description: >-
  A practice crossing, then a block of slow (8.9 m/s, 20 mph) and a block of fast
  (13.4 m/s, 30 mph) traffic, counterbalanced across participants; in each block a
  4 s and a 6 s gap pair among 1.5 s fillers, in a random order.
start: operator_go              # the operator starts each trial (simulated runs start at once)
end:
  timeout: 30.0                 # s
  on_collision: end_trial
inter_trial_interval: 15.0      # s
measures: [outcome, accepted_gap, start_delay, crossing_time, time_to_spare, min_distance, min_ttc]
stream:
  lanes:
    near:
      lag: 2.0
      speed: {factor: speed}
      segments:
        - target: {gap: {factor: gap}, filler: 1.5, before: 2, after: 2}
    far:                        # no lag: the pair sets it
      speed: {factor: speed}
      segments:
        - target: {gap: {factor: gap}, filler: 1.5, before: 2, after: 2}
  pairs:
    - {kind: aligned, near: near, far: far}
block_order: latin_square       # over the two test blocks: half the participants start slow
blocks:
  - name: practice
    kind: practice
    factors:
      speed: [8.9]
      gap: [8.0]
  - name: slow
    kind: test
    factors:
      speed: [8.9]              # m/s
      gap: [4.0, 6.0]           # s
    order: random
  - name: fast
    kind: test
    factors:
      speed: [13.4]             # m/s
      gap: [4.0, 6.0]           # s
    order: random
