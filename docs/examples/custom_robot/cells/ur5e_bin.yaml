name: ur5e_bin
description: Bin picking with a robot of your own — a UR5e from its URDF (ROS2 ur_description layout, primitive geometry) picks parts from a bin with a suction cup and sets them down on a tray.
robot:
  urdf: ../robot/ur5e.urdf          # relative to this file
  srdf: ../robot/ur5e.srdf          # written by `kilobot cells … --write-srdf`, reviewed
  flange_frame: tool0               # ROS-Industrial tool0: z out of the flange
  home: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]   # elbow up, tool pointing down
  acceleration_limits: [8.0, 8.0, 8.0, 10.0, 10.0, 10.0]
tools:
  - name: suction
    kind: suction
    size: [0.04, 0.04]
    tcp: {position: [0.0, 0.0, 0.16]}
    outputs: [1]
    max_payload: 3.0
    geometry:
      - shape: {type: cylinder, radius: 0.035, length: 0.12}    # vacuum generator
        pose: {position: [0.0, 0.0, 0.06]}
      - shape: {type: cylinder, radius: 0.015, length: 0.04}    # bellows cup
        pose: {position: [0.0, 0.0, 0.14]}
obstacles:
  - name: table
    shape: {type: box, half_extents: [0.8, 0.8, 0.02]}
    pose: {position: [0.25, 0.0, -0.02]}   # top at z = 0, the robot's base plane
  - name: tray
    shape: {type: box, half_extents: [0.15, 0.1, 0.04]}
    pose: {position: [0.1, 0.5, 0.04]}     # top at z = 0.08
    color: [0.3, 0.5, 0.3]
bins:
  - name: bin
    pose: {position: [0.5, -0.2, 0.0]}
    inner_size: [0.4, 0.3, 0.15]
camera:
  id: camera
  pose: {position: [0.5, -0.2, 1.2], orientation: [0.0, 1.0, 0.0, 0.0]}   # looks straight down
  fov: [0.8, 0.65]
