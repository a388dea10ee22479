name: bin_mixed
description: Dual-tool bin picking — plates wider than the jaw's largest opening (suction only) mixed with thin pegs whose top is smaller than the suction cup (jaw only).
seed: 3
pose_noise: {position: 0.001, angle: 0.005}
object_types:
  - name: plate
    # 120 × 100 mm: wider than the jaw's 85 mm opening in every direction
    shape: {type: box, half_extents: [0.06, 0.05, 0.02]}
    mass: 0.3
    color: [0.3, 0.6, 0.35]
    symmetry: {axis: z, order: 2}
    grasps:
      - {id: top, tool: suction, pose: {position: [0.0, 0.0, 0.02], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 2}
  - name: peg
    # 24 mm top: smaller than the 30 mm suction cup, so only the jaw holds it
    shape: {type: cylinder, radius: 0.012, length: 0.08}
    mass: 0.1
    color: [0.75, 0.75, 0.2]
    symmetry: {axis: z, order: 8}
    grasps:
      # fingers around the upper part, approaching from the top
      - {id: around, tool: jaw, pose: {position: [0.0, 0.0, 0.025], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 8}
spawns:
  - kind: bin
    bin: bin
    objects:
      - {type: plate, count: 5}
    margin: 0.03
  # the pegs stand away from the walls, where the jaw's fingers can close around them
  - kind: bin
    bin: bin
    objects:
      - {type: peg, count: 8}
    margin: 0.06
