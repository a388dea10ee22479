name: bin_tangled
description: Bin picking with tangled parts — some parts lean against the walls with their grasp face turned to the wall, so nothing can pick them until the vibrator shakes the bin.
seed: 11
object_types:
  - name: part_a
    shape: {type: box, half_extents: [0.04, 0.03, 0.015]}
    mass: 0.15
    color: [0.85, 0.45, 0.15]
    symmetry: {axis: z, order: 2}
    grasps:
      - {id: top, tool: suction, pose: {position: [0.0, 0.0, 0.015], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 2}
spawns:
  - kind: bin
    bin: bin
    objects:
      - {type: part_a, count: 14}
    leaning: 4
