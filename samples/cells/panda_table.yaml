name: panda_table
description: A Franka Panda with its parallel-jaw hand picking small parts from a table tray — the generic (numeric IK) arm.
robot:
  model: panda
  home: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
tools:
  - name: hand
    kind: parallel_jaw
    max_opening: 0.08
    tcp: {position: [0.0, 0.0, 0.1034], orientation: [0.9238795, 0.0, 0.0, -0.3826834]}
    outputs: [1]
    max_payload: 3.0
    geometry:
      - shape: {type: box, half_extents: [0.03, 0.105, 0.035]}
        pose: {position: [0.0, 0.0, 0.045], orientation: [0.9238795, 0.0, 0.0, -0.3826834]}
obstacles:
  - name: table
    shape: {type: box, half_extents: [0.8, 0.8, 0.02]}
    pose: {position: [0.3, 0.0, -0.025]}
bins:
  - name: tray
    pose: {position: [0.5, 0.0, 0.0]}
    inner_size: [0.3, 0.3, 0.06]
camera:
  id: camera
  pose: {position: [0.5, 0.0, 1.1], orientation: [0.0, 1.0, 0.0, 0.0]}
