# yaml-language-server: $schema=../docs/schema/experiment.schema.json
# The demo on the software twin of the Iowa Hank simulator (Powell, Stroh & Thomas):
# the rider's pedal torque drives Hank's flywheel through its 11-speed hub, a servo
# renders the air drag from the speed its microcontroller measures every 21 ms, and the
# bicycle's speed is the flywheel's as the rendering computer receives it 20 ms later.
name: demo-rig
description: >-
  The demo's two-lane street crossing, ridden through Hank's flywheel-and-drag pedal
  unit (gear 7 emulates the 52 kg of rider and bicycle, `bikesim rig gear --mass 52`)
  (the bicycle does not lean: a handlebar unit steers a leaning one, as in
  demo-full-stack.yaml).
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
rider:
  critical_gap: 3.5        # s
  reaction_time: 0.6       # s
  pedal_torque: 40.0       # N m at the cranks
  max_cadence_rpm: 80
participants: [P01, P02]
rig:
  pedal:
    unit: flywheel_drag    # Powell2018Hank: I = 0.152 kg m2, Alfine 11-speed hub
    gear: 7                # emulates 54.0 kg: I (G/r)^2 + J/r^2 on the 24-inch wheel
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
