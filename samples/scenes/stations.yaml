name: stations
description: Station to station — four blocks on station_a to be carried over the screen to station_b.
seed: 2
object_types:
  - name: block
    shape: {type: box, half_extents: [0.03, 0.03, 0.02]}
    mass: 0.2
    color: [0.9, 0.75, 0.2]
    symmetry: {axis: z, order: 4}
    grasps:
      - {id: top, tool: suction, pose: {position: [0.0, 0.0, 0.02], orientation: [0.0, 1.0, 0.0, 0.0]}, symmetry: 4}
spawns:
  - kind: surface
    obstacle: station_a
    objects:
      - {type: block, count: 4}
    spacing: 0.02
