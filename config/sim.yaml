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

# Custom telemetry (as Crazyswarm2's firmware_logging): named log blocks of firmware variables,
# checked against each Crazyflie's log TOC at connect, written to the run folder
# (firmware_log/<robot>.<topic>.csv) and run.mcap (/firmware_log).
firmware_logging:
  custom_topics:
    height:
      frequency: 50           # Hz: 100 / a whole number (10 ms periods)
      vars: [stateEstimate.z, pm.vbat]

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
