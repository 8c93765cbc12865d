# yaml-language-server: $schema=../docs/schema/experiment.schema.json
# The whole simulator at once: the leaning bicycle (Whipple model), SJTU's pedal force
# display and DC-motor handlebar (Yin & Yin 2007), and a KAIST-like Stewart platform with
# classical washout at 10 ms (Kwon et al. 2001). The synthetic rider balances with a
# speed-scheduled LQR while it crosses. Gaps are rear-to-front times at the conflict
# point, in seconds. bench/cosim_overhead.py measures what this stack costs.
name: demo-full-stack
description: >-
  Plumert et al. (2004)-style gap choice on a two-lane street: streams at
  25 mph (11.2 m/s) and 35 mph (15.6 m/s) with gaps from 1.5 to 8 s.
seed: 20041243
timestep: 0.001            # s, the master's base step
traffic:
  scenario: traffic/two-lane-street
  step_length: 0.01        # s, SUMO's step
bicycle:
  preset: Hank24in         # rho 1.184 kg/m3, Cd 1.1, A 0.5 m2 (Powell, Stroh & Thomas)
  rider_mass: 40.0         # kg
  bike_mass: 12.0          # kg
  gear_ratio: 2.0          # wheel revolutions per crank revolution
  lateral:                 # lean and steer: the Whipple model (Meijaard et al. 2007)
    preset: Meijaard2007Scaled24in  # steered by the angle the handlebar unit measures
rider:
  critical_gap: 3.5        # s
  reaction_time: 0.6       # s
  pedal_torque: 40.0       # N m at the cranks
  max_cadence_rpm: 80
  balance_noise: 1.0       # N m, the rider's unsteady upper body
rig:
  pedal:
    unit: motor_generator  # SJTU's pedal force display (Yin & Yin 2007)
    preset: YinYin2007
  handlebar:
    unit: dc_motor         # SJTU's handlebar force display (Yin & Yin 2007)
    preset: YinYin2007
platform:                  # motion cueing (bikesim.rig.platform)
  kind: stewart
  preset: KAIST2001        # 130 kgf payload, 7 Hz (Kwon et al. 2001); geometry assumed
  period: 0.01             # s
participants: [P01, P02]
trials:
  - lanes:
      near: {lag: 2.0, gaps: [1.5, 2.5, 4.0, 2.0], speed: 11.2}
      far: {lag: 4.0, gaps: [2.0, 6.0, 3.0], speed: 11.2}
  - lanes:
      near: {lag: 1.5, gaps: [2.0, 3.0, 5.0, 1.5], speed: 15.6, vehicle: van}
      far: {lag: 3.0, gaps: [1.5, 8.0], speed: 15.6}
  - lanes:
      near: {lag: 1.0, gaps: [3.0, 3.5, 4.5], speed: 11.2}
      far: {lag: 2.0, gaps: [2.5, 2.5, 2.5, 6.0], speed: 11.2, vehicle: truck}
output:
  folder: runs
  log_rate_hz: 100
