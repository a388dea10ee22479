name: pallet_layers
description: Depalletising — three layers of 3 × 3 equal boxes on the pallet; the two-zone suction gripper can take one or two at a time.
seed: 1
occlusion: true  # the camera sees the top layer only, as a real one does
object_types:
  - name: case
    shape: {type: box, half_extents: [0.125, 0.095, 0.1]}
    mass: 2.0
    color: [0.72, 0.58, 0.38]
    symmetry: {axis: z, order: 2}
    grasps:
      # the left zone (TCP x -0.125) over the box centre; `_r` is the same turned by π
      - {id: left, tool: zoned_suction, pose: {position: [0.125, 0.0, 0.1], orientation: [0.0, 1.0, 0.0, 0.0]}}
      - {id: left_r, tool: zoned_suction, pose: {position: [-0.125, 0.0, 0.1], orientation: [0.0, 0.0, 1.0, 0.0]}}
      # the right zone (TCP x +0.125) over the box centre
      - {id: right, tool: zoned_suction, pose: {position: [-0.125, 0.0, 0.1], orientation: [0.0, 1.0, 0.0, 0.0]}}
      - {id: right_r, tool: zoned_suction, pose: {position: [0.125, 0.0, 0.1], orientation: [0.0, 0.0, 1.0, 0.0]}}
spawns:
  - kind: pallet
    pallet: pallet
    type: case
    rows: 3
    cols: 3
    layers: 3
