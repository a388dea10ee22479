name: ur5_dual_tool
description: Dual-use gripper — one UR5 end effector carrying a suction cup and a parallel jaw, used as two logical tools.
robot:
  model: ur5
  home: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
tools:
  - name: suction
    kind: suction
    size: [0.03, 0.03]
    tcp: {position: [0.0, 0.045, 0.17]}
    outputs: [1]
    max_payload: 2.0
    geometry:
      - shape: {type: box, half_extents: [0.04, 0.075, 0.03]}
        pose: {position: [0.0, 0.0, 0.03]}
      - shape: {type: cylinder, radius: 0.015, length: 0.11}
        pose: {position: [0.0, 0.045, 0.115]}
  - name: jaw
    kind: parallel_jaw
    max_opening: 0.085
    tcp: {position: [0.0, -0.04, 0.19]}
    outputs: [2]
    max_payload: 2.0
    geometry:
      - shape: {type: box, half_extents: [0.02, 0.05, 0.03]}
        pose: {position: [0.0, -0.04, 0.09]}
      - shape: {type: box, half_extents: [0.01, 0.006, 0.03]}
        pose: {position: [0.0, -0.088, 0.15]}
      - shape: {type: box, half_extents: [0.01, 0.006, 0.03]}
        pose: {position: [0.0, 0.008, 0.15]}
obstacles:
  - name: table
    shape: {type: box, half_extents: [0.9, 0.9, 0.02]}
    pose: {position: [0.2, 0.0, -0.025]}
  - name: tray
    shape: {type: box, half_extents: [0.2, 0.15, 0.05]}
    pose: {position: [0.05, 0.55, 0.05]}
    color: [0.3, 0.5, 0.3]
bins:
  - name: bin
    pose: {position: [0.55, -0.05, 0.0]}
    inner_size: [0.40, 0.30, 0.15]
camera:
  id: camera
  pose: {position: [0.55, -0.05, 1.3], orientation: [0.0, 1.0, 0.0, 0.0]}
devices:
  - {id: vibrator, kind: vibrator, target: bin}
