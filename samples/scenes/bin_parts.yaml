name: bin_parts
description: Bin picking — twenty flat parts of two kinds dropped at random into the bin, for the suction cup.
seed: 7
pose_noise: {position: 0.001, angle: 0.005}
object_types:
  - name: part_a
    shape: {type: box, half_extents: [0.04, 0.03, 0.015]}
    mass: 0.15
    color: [0.85, 0.45, 0.15]
    symmetry: {axis: z, order: 2}
    grasps:
      # suction on the centre of the top face; the rectangle looks the same turned by π
      - {id: top, tool: suction, pose: {position: [0.0, 0.0, 0.015], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 2}
  - name: part_b
    shape: {type: box, half_extents: [0.03, 0.03, 0.02]}
    mass: 0.12
    color: [0.2, 0.55, 0.8]
    symmetry: {axis: z, order: 4}
    grasps:
      - {id: top, tool: suction, pose: {position: [0.0, 0.0, 0.02], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 4}
spawns:
  - kind: bin
    bin: bin
    objects:
      - {type: part_a, count: 12}
      - {type: part_b, count: 8}
