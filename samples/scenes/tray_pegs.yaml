name: tray_pegs
description: Small pegs standing in the table tray, for the Panda's hand.
seed: 4
object_types:
  - name: peg
    shape: {type: cylinder, radius: 0.015, length: 0.06}
    mass: 0.05
    color: [0.8, 0.3, 0.3]
    symmetry: {axis: z, order: 8}
    grasps:
      - {id: around, tool: hand, pose: {position: [0.0, 0.0, 0.015], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 8}
spawns:
  - kind: bin
    bin: tray
    objects:
      - {type: peg, count: 6}
