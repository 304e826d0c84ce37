# Live daemon against the simulated world in another process: `flockd world config/world.yaml`
# serves the emulated Crazyflies on udp://127.0.0.1:19850+i and streams the fake Vicon to
# 127.0.0.1:51001; `flockd run config/world.yaml` then flies them through the real threads.
# The paper's experiment-3 graph.
robots:
  cf1:
    uri: udp://127.0.0.1:19850
    initial_position_m: [-0.5, 0.5, 0.0]
    offset_m: [-0.5, 0.5, 0.0]
  cf2:
    uri: udp://127.0.0.1:19851
    initial_position_m: [0.5, 0.5, 0.0]
    offset_m: [0.5, 0.5, 0.0]
  cf3:
    uri: udp://127.0.0.1:19852
    initial_position_m: [-0.5, -0.5, 0.0]
    offset_m: [-0.5, -0.5, 0.0]

mocap:
  kind: vicon-udp
  bind: 127.0.0.1:51001
  allowed_sender: 127.0.0.1
  rate_hz: 100                # `flockd world` streams at scenario.mocap_rate_hz (default 100)

graph:
  # By robot name, both ways, weight 1; disabling a robot drops its edges.
  edges:
    - [cf1, cf2]
    - [cf1, cf3]
    - [cf2, cf3]
  pinning: { cf1: 1, cf2: 1, cf3: 1 }
  leader_m: [0.0, 0.0, 0.7]

trust:
  enabled: true

recording:
  enabled: true
  out_dir: runs
  mcap: true

mission:
  takeoff_height_m: 0.7
  takeoff_duration_s: 3.0
  # Times count from the operator's take-off (`flockd ctl takeoff`, key t): a 3 s countdown,
  # then take-off. Nothing flies before that command.
  start: operator
  script:
    - { at_s: 3, do: takeoff }
    - { at_s: 8, do: consensus }
    - { at_s: 63, do: land }

scenario:
  seed: 42
  mocap_rate_hz: 200
  duration_s: 30
  noise:
    sigma_pos_m: 0.005
