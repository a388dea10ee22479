name: ur10_palletizing
description: Mixed-case palletising — a UR10 on a pedestal takes boxes of several sizes from a conveyor and stacks them on a pallet.
robot:
  model: ur10
  home: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
  acceleration_limits: [4.0, 4.0, 6.0, 8.0, 8.0, 8.0]
tools:
  - name: suction_pad
    kind: suction
    size: [0.12, 0.10]  # smaller than the top of the smallest case, so it never overhangs
    tcp: {position: [0.0, 0.0, 0.15]}
    outputs: [1]
    max_payload: 12.0
    geometry:
      - shape: {type: cylinder, radius: 0.04, length: 0.08}
        pose: {position: [0.0, 0.0, 0.04]}
      - shape: {type: box, half_extents: [0.06, 0.05, 0.03]}
        pose: {position: [0.0, 0.0, 0.115]}
obstacles:
  - name: pedestal
    shape: {type: box, half_extents: [0.15, 0.15, 0.295]}
    pose: {position: [0.0, 0.0, -0.305]}
  - name: floor
    shape: {type: box, half_extents: [2.0, 2.0, 0.01]}
    pose: {position: [0.0, 0.0, -0.61]}
conveyors:
  - name: infeed
    pose: {position: [0.85, -0.15, -0.05]}
    size: [0.9, 0.45]
pallets:
  - name: pallet
    pose: {position: [0.0, 0.8, -0.46]}
    size: [0.8, 0.6]
    height: 0.14
    max_stack_height: 0.75
camera:
  id: camera
  pose: {position: [0.85, -0.15, 1.2], orientation: [0.0, 1.0, 0.0, 0.0]}
  fov: [0.9, 0.7]
devices:
  - {id: conveyor, kind: conveyor, target: infeed}
  - {id: pallet_pattern, kind: pallet_pattern, target: pallet}
