description: >-
  Divided arterial, two 3.50 m lanes each way either side of a 2.00 m median,
  80 km/h limit, 600 m long. The rider crosses northwards at x = 300 m: the
  two eastbound lanes from the kerb outwards, the median, then the two
  westbound lanes from the median to the far kerb.
parametric:
  directions: two-way
  lanes_per_direction: 2
  lane_width: 3.50        # m
  median_width: 2.00      # m
  speed_limit: 22.22      # m/s (80 km/h)
  length: 600.0           # m
  crossing_x: 300.0       # m from the west end
lanes:                    # name: SUMO lane, in crossing order
  near_1: eastbound_0     # kerb lane
  near_2: eastbound_1     # next to the median
  far_1: westbound_1      # next to the median
  far_2: westbound_0      # far kerb lane
