name: ur5_bin
description: Bin picking — a UR5 with a suction cup picks parts from a bin and places them on a tray table.
robot:
  model: ur5
  home: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
  acceleration_limits: [8.0, 8.0, 8.0, 10.0, 10.0, 10.0]
tools:
  - name: suction
    kind: suction
    size: [0.04, 0.04]
    tcp: {position: [0.0, 0.0, 0.16]}
    outputs: [1]
    max_payload: 3.0
    geometry:
      - shape: {type: cylinder, radius: 0.035, length: 0.12}
        pose: {position: [0.0, 0.0, 0.06]}
      - shape: {type: cylinder, radius: 0.015, length: 0.04}
        pose: {position: [0.0, 0.0, 0.14]}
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
    inner_size: [0.40, 0.30, 0.18]
camera:
  id: camera
  pose: {position: [0.55, -0.05, 1.3], orientation: [0.0, 1.0, 0.0, 0.0]}
  fov: [0.8, 0.65]
devices:
  - {id: vibrator, kind: vibrator, target: bin}
