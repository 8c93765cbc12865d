# yaml-language-server: $schema=../docs/schema/experiment.schema.json
# A participant trial in real time on a rig over the UDP link (docs/rig-protocol.md).
# Rehearse it without hardware, the virtual rig in one terminal and the session in another:
#
#   bikesim virtual-rig --listen udp://127.0.0.1:9000 --rig experiments/demo-realtime.yaml \
#       --rider experiments/rigs/push-off.csv
#   bikesim run experiments/demo-realtime.yaml --realtime --rig udp://127.0.0.1:9000
name: demo-realtime
description: >-
  One two-lane crossing at 25 mph (11.2 m/s) ridden in real time through the rig: the
  SJTU pedal force display renders the road's resistance, a Stewart platform cues the
  bicycle's motion.
seed: 20261214
timestep: 0.001            # s, the master's base step (1 kHz)
traffic:
  scenario: traffic/two-lane-street
  step_length: 0.01        # s, SUMO's step
bicycle:
  preset: Hank24in         # rho 1.184 kg/m3, Cd 1.1, A 0.5 m2 (Powell, Stroh & Thomas)
  rider_mass: 40.0         # kg
  bike_mass: 12.0          # kg
  gear_ratio: 2.0          # wheel revolutions per crank revolution
rider:                     # the synthetic rider of simulated runs (and of the warm-up)
  critical_gap: 3.5        # s
  reaction_time: 0.6       # s
  pedal_torque: 30.0       # N m at the cranks
  max_cadence_rpm: 80
rig:
  pedal:
    unit: motor_generator  # SJTU's pedal force display (Yin & Yin 2007)
    preset: YinYin2007
  link:                    # the rig's UDP link in real-time mode
    rate_hz: 500           # sensor packets per second; the PC answers each
    watchdog: 0.05         # s without a valid sensor packet before the failsafe
    brake_force_max: 300   # N at the road per wheel, lever fully pulled (calibrate)
platform:
  kind: stewart
  preset: KAIST2001        # 130 kgf payload, 7 Hz (Kwon et al. 2001); geometry assumed
  period: 0.01             # s
participants: [P01]
trials:
  - lanes:
      near: {lag: 1.0, gaps: [6.0, 2.0], speed: 11.2}
      far: {lag: 1.5, gaps: [7.0, 2.0], speed: 11.2}
output:
  folder: runs
  log_rate_hz: 100
