description: >-
  Two-lane urban street, one 3.25 m lane each way with no median and a
  50 km/h limit, 400 m long. The rider crosses northwards in the middle:
  first the eastbound lane (traffic from the left), then the westbound lane.
parametric:
  directions: two-way
  lanes_per_direction: 1
  lane_width: 3.25        # m
  median_width: 0.0       # m, none
  speed_limit: 13.89      # m/s (50 km/h)
  length: 400.0           # m
  crossing_x: 200.0       # m from the west end
lanes:                    # name: SUMO lane, in crossing order
  near_1: eastbound_0
  far_1: westbound_0
