# flockd config template for a real lab: three Crazyflies, one Crazyradio, Vicon Tracker UDP.
# Copy it, then change robots, addresses and the mocap addresses. `flockd check <file>` prints what
# flockd understood. Unknown keys are errors; every key below that is marked "default" may be left
# out. Frame: Vicon world frame, x forward, y left, z up, metres.

# Robots, in graph order: the i-th enabled robot is row/column i of graph.adjacency.
# Alternatively `robots_from: crazyflies.yaml` (a Crazyswarm2 file, relative to this file) supplies
# enabled/uri/initial_position/type; entries here then only add or override fields by name.
robots:
  cf1:
    # radio://<dongle index or serial>/<channel 0..125>/<250K|1M|2M>/<address, hex>
    # optional ?safelink=0|1&autoping=0|1&ackfilter=0|1 (all default 1). Addresses must be unique
    # per channel, and with packed-broadcast poses their last byte (the CF id) too.
    uri: radio://0/80/2M/E7E7E7E7E1
    initial_position_m: [-0.5, 0.5, 0.0]   # where it stands before take-off (inside the volume)
    offset_m: [-0.5, 0.5, 0.0]             # formation offset Δ_i from the leader reference
    mocap_name: cf1                        # Vicon object name (default: the robot name)
    type: cf21                             # see robot_types (default: built-in defaults)
    enabled: true                          # default true; disabled robots are not in the graph
    firmware_params:                       # optional: set at connect, override the top-level ones
      locSrv.extPosStdDev: 0.01
  cf2:
    uri: radio://0/80/2M/E7E7E7E7E2
    initial_position_m: [0.5, 0.5, 0.0]
    offset_m: [0.5, 0.5, 0.0]
    type: cf21
  cf3:
    uri: radio://0/80/2M/E7E7E7E7E3
    initial_position_m: [-0.5, -0.5, 0.0]
    offset_m: [-0.5, -0.5, 0.0]
    type: cf21

# Crazyflie parameters written at every connect (as Crazyswarm2's firmware_params), "group.name":
# number; the type comes from the Crazyflie's param TOC. Optional (default: none).
firmware_params:
  stabilizer.estimator: 2     # 2 = Kalman (fuses the mocap positions; set by default when absent)

# Custom telemetry (as Crazyswarm2's firmware_logging; also under robot_types.<t> and robots.<r>,
# merged per topic, the more specific replacing). Optional (default: none). Each topic is one log
# block, checked against the Crazyflie's log TOC at connect and written to
# firmware_log/<robot>.<topic>.csv and run.mcap. frequency: 100 Hz / a whole number; 1..9 vars;
# all topics + 10/s of flockd's telemetry must fit in radio.setpoint_rate_hz.
# firmware_logging:
#   enabled: true
#   custom_topics:
#     height: { frequency: 50, vars: [stateEstimate.z, pm.vbat] }

# Zenoh topics and command queries for other machines (README "Zenoh"; a flockd built with
# `--features zenoh`). Optional (default: off). With no listen/connect entry no port is opened.
# zenoh:
#   listen: [tcp/127.0.0.1:7447] # default none; whoever reaches it can land/kill (commands: safety)
#   prefix: lab1                 # keys lab1/cf1/pose, lab1/all/land ... (default none)
#   pose_rate_hz: 50             # default 50; status_rate_hz default 5
#   commands: safety             # none | safety (land, emergency land, kill) | all (default safety)

robot_types:
  cf21:
    mass_kg: 0.032            # simulator airframe only (default 0.032)
    hover_thrust_pwm: 40000   # calibrate: typically 36000-45000 (default: controller.hover_thrust_pwm)

radio:
  dongles:                    # optional: what each dongle is, so its limits are checked
    - dongle: 0               # index or serial, as in the URIs
      kind: crazyradio2       # crazyradio-pa | crazyradio2 (CR2: channels 0..100, no 250K)
      inline_mode: true       # Crazyradio 2.0 firmware 5.1+ only; ~1400 packets/s instead of ~300
                              # (inline mode reaches only 2M: with a 1M Crazyflie the dongle runs legacy)
      firmware: "5.4"         # optional: crazyradio-pa "0.53" | "99.55"; crazyradio2 "1.x" | "1.2.1" |
                              # "5.0".."5.9" (`flockd scan` prints it). A PA on 0.53 cannot broadcast:
                              # its poses go unicast, one acked packet per Crazyflie per pose tick.
                              # Not declared: the slowest is budgeted (PA 0.53; CR2 1.x, or 5.4 inline)
    # A spare (optional): a second dongle of the same kind, plugged in and idle; if dongle 0 fails
    # (unplugged, USB gone) its links move there at once (measured in the simulator: 4 ms).
    # Robots' URIs keep naming dongle 0.
    # - { dongle: 1, kind: crazyradio2, inline_mode: true, firmware: "5.4", spare_for: 0 }
      # A Crazyradio PA carries about 300 acked packets/s once it serves several Crazyflies:
      # `flockd check` refuses a swarm that does not fit and says what to change.
  setpoint_rate_hz: 100       # per UAV; must divide controller.rate_hz (default 100)
  pose_streaming: packed-broadcast   # packed-broadcast | unicast (default packed-broadcast)
  pose_rate_hz: 100           # per UAV; must divide controller.rate_hz (default 100)
  broadcast_repeats: 2        # broadcasts are not acked (1..5, default 2)
  link_lost_timeout_ms: 250   # no ack for this long = link lost (20..400, default 250)

mocap:
  kind: vicon-udp             # vicon-udp | vicon-datastream | sim | replay
  bind: 127.0.0.1:51001       # set to the mocap NIC's IP (default 127.0.0.1:51001)
  allowed_sender: 127.0.0.1   # required: the Vicon (Tracker) PC's IP, or IP:port, whose datagrams are believed;
                              # never derived from bind. Or `accept_any_sender: true` (warned: any process
                              # that can reach the port then steers the UAVs)
  # vicon-datastream: server: 192.168.10.1:801   replay: replay_file: capture.bin
  rate_hz: 200                # the Tracker's output rate (default 200): staleness and the rate alert
  stale_frames: 3             # a body missing this many frames is invalid (default 3)
  flight_volume:              # positions outside are rejected; slots must be inside
    min_m: [-1.5, -1.5, 0.0]
    max_m: [1.5, 1.5, 2.0]
  max_speed_mps: 3.0          # outlier gate (default 3.0)

graph:
  # a_ij >= 0: weight with which UAV i uses UAV j's information. Every UAV must reach a pinned
  # UAV along a_ij > 0 (paper Assumptions 1-2). By robot name:
  #   edges: [[a, b], [a, b, w]]        both ways (a_ab = a_ba = w, default 1)
  #   directed_edges: [[i, j, w]]       one way: i listens to j
  # an edge or pinning entry naming a disabled robot is dropped, so disabling or adding a robot
  # needs no other edit. The matrix form is accepted too: `adjacency: [[0, 1, 1], …]` (row i,
  # column j, robots in config order) with `pinning: [1, 1, 1]`.
  edges:
    - [cf1, cf2]
    - [cf1, cf3]
    - [cf2, cf3]
  pinning: { cf1: 1, cf2: 1, cf3: 1 }   # g_i >= 0 by name (unlisted: 0), at least one > 0
  leader_m: [0.0, 0.0, 0.7]   # leader (virtual reference) x_0

controller:
  rate_hz: 200                # control loop, divides 1000 (default 200)
  lambda_per_s: 1.0           # sliding surface r = ė + λe (default 1.0)
  q: [[0.16, 0.0], [0.0, 0.16]]   # Riccati weights, 2x2 SPD (defaults give K = 0.4 I)
  r: [[1.0, 0.0], [0.0, 1.0]]
  tilt_limit_deg: 20.0        # roll/pitch clip (default 20, max 30)
  k_pz: 6.25                  # altitude PD(+I): 1/s^2, 1/s, 1/s^3 (defaults 6.25, 5.0, 1.0)
  k_dz: 5.0
  k_iz: 1.0
  integral_limit_mps2: 2.0    # clamp on the integral term (default 2.0)
  k_psi: 2.0                  # yaw hold, 1/s (default 2.0)
  yaw_rate_limit_deg_s: 90.0  # (default 90)
  hover_thrust_pwm: 40000     # default for robot types that do not set it
  thrust_min_pwm: 10000
  thrust_max_pwm: 60000
  noise:                      # assumption for the bound report (controller-math §2)
    sigma_pos_m: 0.005
    sigma_vel_mps: 0.02
    leader_bound_m: 0.0       # virtual leader: 0

trust:
  enabled: true               # adapt edge weights d_ij (default true)
  theta_m: 0.1                # τ = ½ at this deviation from the neighbourhood mean (default 0.1)
  eta_per_s: 2.0              # adaptation rate (default 2.0)
  # edges: [{from: cf3, to: cf1, theta_m: 0.2}]   # per-edge θ: cf3's trust in cf1

failsafe:
  link_lost_action: swarm     # swarm | uav: who lands when a link is lost (default swarm)
  mocap_stale_hold_ms: 100    # a UAV without a valid pose levels out for this long, then the swarm lands (default 100)
  battery_low_v: 3.3          # land below this (default 3.3)
  onboard_landing: true       # a Crazyflie whose link fails or whose poses are lost lands on its own onboard commander (default true)
  onboard_landing_after_ms: 100  # "fails" = no ack for this long, 20..400 (default 100; the firmware levels out at 500)
  loop_overrun_count: 10      # missed control deadlines in a row (no on-time tick between) -> land: a 50 ms stall at 200 Hz (default 10)

mission:
  # What starts the script: `operator` (default) = the operator's take-off (key t, `flockd ctl
  # takeoff`); nothing leaves the ground before it. `auto` starts the script as soon as every
  # Crazyflie is connected and tracked, with no operator action (a warning says so at start).
  start: operator
  takeoff_height_m: 0.7       # default: graph.leader_m z
  takeoff_duration_s: 3.0
  # hover_hold_s: 2.0         # only without a script: consensus at take-off + hold (default 2.0)
  land_duration_s: 3.0
  script:                     # takeoff | hold | consensus | land, strictly increasing at_s
    # Times count from the operator's take-off; the view counts down to the scripted take-off
    # (land, emergency land, kill or quit cancel the script).
    - { at_s: 3, do: takeoff }  # a 3 s countdown: step back from the flight area
    - { at_s: 8, do: consensus }

recording:
  enabled: true               # flockd run records only when true (flockd sim always writes its run folder)
  out_dir: runs               # relative to the working directory
  mcap: false                 # true: also run.mcap in the run folder (Foxglove; JSON channels, see README)
