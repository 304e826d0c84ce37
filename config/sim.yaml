# Simulator config: the paper's experiment-3 graph with simulated mocap and noise; each emulated
# Crazyflie is also reachable as udp://127.0.0.1:19850+i for cflib/cfclient.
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
  kind: sim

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
  mcap: true                  # also run.mcap (open it in Foxglove)

scenario:
  seed: 42
  duration_s: 30
  noise:
    sigma_pos_m: 0.005
