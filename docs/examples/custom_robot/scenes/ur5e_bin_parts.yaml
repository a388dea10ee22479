name: ur5e_bin_parts
description: Ten small parts of two kinds dropped into the bin of the UR5e cell, for its suction cup.
cell: ur5e_bin     # optional: makes this the cell's default scene
seed: 3
pose_noise: {position: 0.001, angle: 0.005}
object_types:
  - name: bracket
    shape: {type: box, half_extents: [0.04, 0.025, 0.01]}
    mass: 0.1
    color: [0.85, 0.45, 0.15]
    symmetry: {axis: z, order: 2}
    grasps:
      # the suction cup on the centre of the top face (TCP z into the part)
      - {id: top, tool: suction, pose: {position: [0.0, 0.0, 0.01], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 2}
  - name: cap
    shape: {type: cylinder, radius: 0.03, length: 0.025}
    mass: 0.08
    color: [0.2, 0.55, 0.8]
    symmetry: {axis: z, order: 8}
    grasps:
      - {id: top, tool: suction, pose: {position: [0.0, 0.0, 0.0125], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 8}
spawns:
  - kind: bin
    bin: bin          # the cell's bin of that name
    objects:
      - {type: bracket, count: 6}
      - {type: cap, count: 4}
