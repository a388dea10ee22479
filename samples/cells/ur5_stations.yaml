name: ur5_stations
description: Geometric motion planning — a UR5 carries parts between two stations separated by a tall screen that a joint line would hit.
robot:
  model: ur5
  home: [-0.9, -1.57, 1.57, -1.57, -1.57, 0.0]  # over station A, clear of the screen
tools:
  - name: suction
    kind: suction
    size: [0.04, 0.04]
    tcp: {position: [0.0, 0.0, 0.16]}
    outputs: [1]
    geometry:
      - shape: {type: cylinder, radius: 0.035, length: 0.12}
        pose: {position: [0.0, 0.0, 0.06]}
      - shape: {type: cylinder, radius: 0.015, length: 0.04}
        pose: {position: [0.0, 0.0, 0.14]}
obstacles:
  - name: table
    shape: {type: box, half_extents: [0.9, 0.9, 0.02]}
    pose: {position: [0.2, 0.0, -0.025]}
  - name: station_a
    shape: {type: box, half_extents: [0.12, 0.12, 0.05]}
    pose: {position: [0.5, -0.35, 0.05]}
    color: [0.3, 0.45, 0.65]
  - name: station_b
    shape: {type: box, half_extents: [0.12, 0.12, 0.05]}
    pose: {position: [0.5, 0.35, 0.05]}
    color: [0.3, 0.45, 0.65]
  - name: screen
    shape: {type: box, half_extents: [0.18, 0.01, 0.3]}
    pose: {position: [0.52, 0.0, 0.3]}
    color: [0.75, 0.35, 0.3]
  # a cable duct over the cell: the arm cannot swing over its head, it must go round the screen
  - name: cable_duct
    shape: {type: box, half_extents: [0.6, 0.6, 0.02]}
    pose: {position: [0.1, 0.0, 0.8]}
    color: [0.55, 0.55, 0.6]
camera:
  id: camera
  pose: {position: [0.5, -0.35, 1.2], orientation: [0.0, 1.0, 0.0, 0.0]}
