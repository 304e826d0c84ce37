# 49 Crazyflies in a 7×7 grid, 0.6 m apart (issue 16): grid-neighbour edges, corners and centre pinned,
# the centre one pushed 0.3 m at 9 s. Radio plan by `flockd check --plan` (9 × Crazyradio 2.0, inline).
# Written by `flockd check --plan` (9 × Crazyradio 2.0 (inline mode)); the config's comments are not kept.
robots:
  cf1:
    uri: radio://0/80/2M/E7E7E7E701
    offset_m:
    - -1.8
    - -1.8
    - 0.0
  cf2:
    uri: radio://0/80/2M/E7E7E7E702
    offset_m:
    - -1.2
    - -1.8
    - 0.0
  cf3:
    uri: radio://0/80/2M/E7E7E7E703
    offset_m:
    - -0.6
    - -1.8
    - 0.0
  cf4:
    uri: radio://0/80/2M/E7E7E7E704
    offset_m:
    - 0.0
    - -1.8
    - 0.0
  cf5:
    uri: radio://0/80/2M/E7E7E7E705
    offset_m:
    - 0.6
    - -1.8
    - 0.0
  cf6:
    uri: radio://0/80/2M/E7E7E7E706
    offset_m:
    - 1.2
    - -1.8
    - 0.0
  cf7:
    uri: radio://1/90/2M/E7E7E7E707
    offset_m:
    - 1.8
    - -1.8
    - 0.0
  cf8:
    uri: radio://1/90/2M/E7E7E7E708
    offset_m:
    - -1.8
    - -1.2
    - 0.0
  cf9:
    uri: radio://1/90/2M/E7E7E7E709
    offset_m:
    - -1.2
    - -1.2
    - 0.0
  cf10:
    uri: radio://1/90/2M/E7E7E7E70A
    offset_m:
    - -0.6
    - -1.2
    - 0.0
  cf11:
    uri: radio://1/90/2M/E7E7E7E70B
    offset_m:
    - 0.0
    - -1.2
    - 0.0
  cf12:
    uri: radio://2/100/2M/E7E7E7E70C
    offset_m:
    - 0.6
    - -1.2
    - 0.0
  cf13:
    uri: radio://2/100/2M/E7E7E7E70D
    offset_m:
    - 1.2
    - -1.2
    - 0.0
  cf14:
    uri: radio://2/100/2M/E7E7E7E70E
    offset_m:
    - 1.8
    - -1.2
    - 0.0
  cf15:
    uri: radio://2/100/2M/E7E7E7E70F
    offset_m:
    - -1.8
    - -0.6
    - 0.0
  cf16:
    uri: radio://2/100/2M/E7E7E7E710
    offset_m:
    - -1.2
    - -0.6
    - 0.0
  cf17:
    uri: radio://2/100/2M/E7E7E7E711
    offset_m:
    - -0.6
    - -0.6
    - 0.0
  cf18:
    uri: radio://3/70/2M/E7E7E7E712
    offset_m:
    - 0.0
    - -0.6
    - 0.0
  cf19:
    uri: radio://3/70/2M/E7E7E7E713
    offset_m:
    - 0.6
    - -0.6
    - 0.0
  cf20:
    uri: radio://3/70/2M/E7E7E7E714
    offset_m:
    - 1.2
    - -0.6
    - 0.0
  cf21:
    uri: radio://3/70/2M/E7E7E7E715
    offset_m:
    - 1.8
    - -0.6
    - 0.0
  cf22:
    uri: radio://3/70/2M/E7E7E7E716
    offset_m:
    - -1.8
    - 0.0
    - 0.0
  cf23:
    uri: radio://4/60/2M/E7E7E7E717
    offset_m:
    - -1.2
    - 0.0
    - 0.0
  cf24:
    uri: radio://4/60/2M/E7E7E7E718
    offset_m:
    - -0.6
    - 0.0
    - 0.0
  cf25:
    uri: radio://4/60/2M/E7E7E7E719
    offset_m:
    - 0.0
    - 0.0
    - 0.0
  cf26:
    uri: radio://4/60/2M/E7E7E7E71A
    offset_m:
    - 0.6
    - 0.0
    - 0.0
  cf27:
    uri: radio://4/60/2M/E7E7E7E71B
    offset_m:
    - 1.2
    - 0.0
    - 0.0
  cf28:
    uri: radio://4/60/2M/E7E7E7E71C
    offset_m:
    - 1.8
    - 0.0
    - 0.0
  cf29:
    uri: radio://5/50/2M/E7E7E7E71D
    offset_m:
    - -1.8
    - 0.6
    - 0.0
  cf30:
    uri: radio://5/50/2M/E7E7E7E71E
    offset_m:
    - -1.2
    - 0.6
    - 0.0
  cf31:
    uri: radio://5/50/2M/E7E7E7E71F
    offset_m:
    - -0.6
    - 0.6
    - 0.0
  cf32:
    uri: radio://5/50/2M/E7E7E7E720
    offset_m:
    - 0.0
    - 0.6
    - 0.0
  cf33:
    uri: radio://5/50/2M/E7E7E7E721
    offset_m:
    - 0.6
    - 0.6
    - 0.0
  cf34:
    uri: radio://6/40/2M/E7E7E7E722
    offset_m:
    - 1.2
    - 0.6
    - 0.0
  cf35:
    uri: radio://6/40/2M/E7E7E7E723
    offset_m:
    - 1.8
    - 0.6
    - 0.0
  cf36:
    uri: radio://6/40/2M/E7E7E7E724
    offset_m:
    - -1.8
    - 1.2
    - 0.0
  cf37:
    uri: radio://6/40/2M/E7E7E7E725
    offset_m:
    - -1.2
    - 1.2
    - 0.0
  cf38:
    uri: radio://6/40/2M/E7E7E7E726
    offset_m:
    - -0.6
    - 1.2
    - 0.0
  cf39:
    uri: radio://6/40/2M/E7E7E7E727
    offset_m:
    - 0.0
    - 1.2
    - 0.0
  cf40:
    uri: radio://7/30/2M/E7E7E7E728
    offset_m:
    - 0.6
    - 1.2
    - 0.0
  cf41:
    uri: radio://7/30/2M/E7E7E7E729
    offset_m:
    - 1.2
    - 1.2
    - 0.0
  cf42:
    uri: radio://7/30/2M/E7E7E7E72A
    offset_m:
    - 1.8
    - 1.2
    - 0.0
  cf43:
    uri: radio://7/30/2M/E7E7E7E72B
    offset_m:
    - -1.8
    - 1.8
    - 0.0
  cf44:
    uri: radio://7/30/2M/E7E7E7E72C
    offset_m:
    - -1.2
    - 1.8
    - 0.0
  cf45:
    uri: radio://8/20/2M/E7E7E7E72D
    offset_m:
    - -0.6
    - 1.8
    - 0.0
  cf46:
    uri: radio://8/20/2M/E7E7E7E72E
    offset_m:
    - 0.0
    - 1.8
    - 0.0
  cf47:
    uri: radio://8/20/2M/E7E7E7E72F
    offset_m:
    - 0.6
    - 1.8
    - 0.0
  cf48:
    uri: radio://8/20/2M/E7E7E7E730
    offset_m:
    - 1.2
    - 1.8
    - 0.0
  cf49:
    uri: radio://8/20/2M/E7E7E7E731
    offset_m:
    - 1.8
    - 1.8
    - 0.0
mocap:
  kind: sim
  flight_volume:
    min_m:
    - -3.0
    - -3.0
    - 0.0
    max_m:
    - 3.0
    - 3.0
    - 2.0
graph:
  edges:
  - - cf1
    - cf2
  - - cf1
    - cf8
  - - cf2
    - cf3
  - - cf2
    - cf9
  - - cf3
    - cf4
  - - cf3
    - cf10
  - - cf4
    - cf5
  - - cf4
    - cf11
  - - cf5
    - cf6
  - - cf5
    - cf12
  - - cf6
    - cf7
  - - cf6
    - cf13
  - - cf7
    - cf14
  - - cf8
    - cf9
  - - cf8
    - cf15
  - - cf9
    - cf10
  - - cf9
    - cf16
  - - cf10
    - cf11
  - - cf10
    - cf17
  - - cf11
    - cf12
  - - cf11
    - cf18
  - - cf12
    - cf13
  - - cf12
    - cf19
  - - cf13
    - cf14
  - - cf13
    - cf20
  - - cf14
    - cf21
  - - cf15
    - cf16
  - - cf15
    - cf22
  - - cf16
    - cf17
  - - cf16
    - cf23
  - - cf17
    - cf18
  - - cf17
    - cf24
  - - cf18
    - cf19
  - - cf18
    - cf25
  - - cf19
    - cf20
  - - cf19
    - cf26
  - - cf20
    - cf21
  - - cf20
    - cf27
  - - cf21
    - cf28
  - - cf22
    - cf23
  - - cf22
    - cf29
  - - cf23
    - cf24
  - - cf23
    - cf30
  - - cf24
    - cf25
  - - cf24
    - cf31
  - - cf25
    - cf26
  - - cf25
    - cf32
  - - cf26
    - cf27
  - - cf26
    - cf33
  - - cf27
    - cf28
  - - cf27
    - cf34
  - - cf28
    - cf35
  - - cf29
    - cf30
  - - cf29
    - cf36
  - - cf30
    - cf31
  - - cf30
    - cf37
  - - cf31
    - cf32
  - - cf31
    - cf38
  - - cf32
    - cf33
  - - cf32
    - cf39
  - - cf33
    - cf34
  - - cf33
    - cf40
  - - cf34
    - cf35
  - - cf34
    - cf41
  - - cf35
    - cf42
  - - cf36
    - cf37
  - - cf36
    - cf43
  - - cf37
    - cf38
  - - cf37
    - cf44
  - - cf38
    - cf39
  - - cf38
    - cf45
  - - cf39
    - cf40
  - - cf39
    - cf46
  - - cf40
    - cf41
  - - cf40
    - cf47
  - - cf41
    - cf42
  - - cf41
    - cf48
  - - cf42
    - cf49
  - - cf43
    - cf44
  - - cf44
    - cf45
  - - cf45
    - cf46
  - - cf46
    - cf47
  - - cf47
    - cf48
  - - cf48
    - cf49
  pinning:
    cf1: 1
    cf7: 1
    cf25: 1
    cf43: 1
    cf49: 1
  leader_m:
  - 0.0
  - 0.0
  - 0.7
scenario:
  seed: 49
  duration_s: 35
  noise:
    sigma_pos_m: 0.005
  disturbances:
  - at_s: 9
    uav: cf25
    kind: push
    offset_m:
    - 0.3
    - 0.0
    - 0.0
    duration_s: 1.5
radio:
  dongles:
  - dongle: 0
    kind: crazyradio2
    inline_mode: true
  - dongle: 1
    kind: crazyradio2
    inline_mode: true
  - dongle: 2
    kind: crazyradio2
    inline_mode: true
  - dongle: 3
    kind: crazyradio2
    inline_mode: true
  - dongle: 4
    kind: crazyradio2
    inline_mode: true
  - dongle: 5
    kind: crazyradio2
    inline_mode: true
  - dongle: 6
    kind: crazyradio2
    inline_mode: true
  - dongle: 7
    kind: crazyradio2
    inline_mode: true
  - dongle: 8
    kind: crazyradio2
    inline_mode: true
