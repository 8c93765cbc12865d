description: >-
  One-way residential street with a single 3.50 m lane and a 30 km/h limit,
  200 m long. Traffic comes from the rider's left; the rider waits at the
  south kerb in the middle of the street and crosses northwards.
parametric:
  directions: one-way
  lanes_per_direction: 1
  lane_width: 3.50        # m
  speed_limit: 8.33       # m/s (30 km/h)
  length: 200.0           # m, from the west end (x = 0) to the east end
  crossing_x: 100.0       # m from the west end
lanes:                    # name: SUMO lane, in crossing order
  near_1: eastbound_0
