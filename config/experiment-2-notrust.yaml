# Experiment 2 with trust OFF (d_ij = 1): the baseline that shows what trust buys and costs.
# Paper Section 7.2, flight test 2: adjacency (65), g_2 = 3
# Three Crazyflies, leader reference (0, 0, 0.7) m, offsets from Section 7, default gains of
# controller-math §9, trust on. The scenario pushes UAV 1 at ~9 s (simulator only).
# Addresses follow the Crazyswarm convention E7E7E7E7<id>; the simulator serves them on an
# emulated Crazyradio.

robots:
  cf1:
    uri: radio://0/80/2M/E7E7E7E7E1
    initial_position_m: [-0.5, 0.5, 0.0]
    offset_m: [-0.5, 0.5, 0.0]
  cf2:
    uri: radio://0/80/2M/E7E7E7E7E2
    initial_position_m: [0.5, 0.5, 0.0]
    offset_m: [0.5, 0.5, 0.0]
  cf3:
    uri: radio://0/80/2M/E7E7E7E7E3
    initial_position_m: [-0.5, -0.5, 0.0]
    offset_m: [-0.5, -0.5, 0.0]

radio:
  dongles:
    - dongle: 0
      kind: crazyradio2      # emulated in `flockd sim`; a PA cannot carry 3 CFs at 200 Hz
      inline_mode: true
  setpoint_rate_hz: 200      # the paper sends every 200 Hz command
  pose_streaming: packed-broadcast

mocap:
  kind: sim

graph:
  # a_ij: i listens to j (paper eq. (65))
  # By robot name, both ways (a_ij = a_ji); disabling a robot drops its edges.
  edges:
    - [cf1, cf2, 2]
    - [cf1, cf3, 2]
    - [cf2, cf3, 3]
  pinning: { cf2: 3 }
  leader_m: [0.0, 0.0, 0.7]

controller:
  rate_hz: 200
  lambda_per_s: 1.0
  q: [[0.16, 0.0], [0.0, 0.16]]
  r: [[1.0, 0.0], [0.0, 1.0]]
  tilt_limit_deg: 20.0
  noise:
    sigma_pos_m: 0.005
    sigma_vel_mps: 0.02

trust:
  enabled: false
  theta_m: 0.1
  eta_per_s: 2.0

mission:
  takeoff_height_m: 0.7
  takeoff_duration_s: 3.0
  # take off, hold, consensus from t = 5 s (paper: "In the first 5 seconds, altitude control ...")
  script:
    - { at_s: 0, do: takeoff }
    - { at_s: 5, do: consensus }

scenario:
  seed: 2
  duration_s: 35
  noise:
    sigma_pos_m: 0.005
  disturbances:
    - { at_s: 9, uav: cf1, kind: push, offset_m: [0.6, 0.0, 0.0], duration_s: 1.5 }
