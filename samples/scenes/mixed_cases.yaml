name: mixed_cases
description: Mixed-case palletising — cases of three footprints (a full, a half and a quarter of 40 × 30 cm, all 20 cm high) arrive one at a time on the infeed conveyor, to be stacked on the pallet.
seed: 5
object_types:
  - name: case_s
    shape: {type: box, half_extents: [0.1, 0.075, 0.1]}
    mass: 1.5
    color: [0.8, 0.65, 0.4]
    symmetry: {axis: z, order: 2}
    grasps:
      - {id: top, tool: suction_pad, pose: {position: [0.0, 0.0, 0.1], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 2}
  - name: case_m
    shape: {type: box, half_extents: [0.2, 0.075, 0.1]}
    mass: 3.0
    color: [0.7, 0.55, 0.35]
    symmetry: {axis: z, order: 2}
    grasps:
      - {id: top, tool: suction_pad, pose: {position: [0.0, 0.0, 0.1], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 2}
  - name: case_l
    shape: {type: box, half_extents: [0.2, 0.15, 0.1]}
    mass: 6.0
    color: [0.6, 0.47, 0.3]
    symmetry: {axis: z, order: 2}
    grasps:
      - {id: top, tool: suction_pad, pose: {position: [0.0, 0.0, 0.1], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 2}
spawns:
  - kind: conveyor
    conveyor: infeed
    sequence: [case_l, case_m, case_s, case_s, case_m, case_l]
    repeat: 2
