name: ur10_depalletizing
description: Multi-pick depalletising — a UR10 with a two-zone suction gripper takes one or two boxes at a time off a pallet onto a conveyor.
robot:
  model: ur10
  home: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
  acceleration_limits: [4.0, 4.0, 6.0, 8.0, 8.0, 8.0]
tools:
  - name: zoned_suction
    kind: suction
    size: [0.50, 0.18]  # narrower than a case (19 cm): it never rests on the neighbours
    tcp: {position: [0.0, 0.0, 0.16]}
    outputs: [1, 2]
    max_payload: 20.0
    zones:
      - {name: left, offset: [-0.125, 0.0], size: [0.25, 0.18], output: 1}
      - {name: right, offset: [0.125, 0.0], size: [0.25, 0.18], output: 2}
    geometry:
      - shape: {type: cylinder, radius: 0.045, length: 0.09}
        pose: {position: [0.0, 0.0, 0.045]}
      # the plate carrying the cups ends 6 cm above the TCP: the compliant bellows cups
      # below it are not modelled (so the tool never "hits" the neighbours of what it picks)
      - shape: {type: box, half_extents: [0.21, 0.05, 0.02]}
        pose: {position: [0.0, 0.0, 0.08]}
obstacles:
  - name: pedestal
    shape: {type: box, half_extents: [0.15, 0.15, 0.295]}
    pose: {position: [0.0, 0.0, -0.305]}
  - name: floor
    shape: {type: box, half_extents: [2.0, 2.0, 0.01]}
    pose: {position: [0.0, 0.0, -0.61]}
pallets:
  - name: pallet
    pose: {position: [0.85, 0.0, -0.46]}
    size: [0.8, 0.6]
    height: 0.14
conveyors:
  - name: outfeed
    pose: {position: [0.0, 0.85, -0.15]}
    size: [0.6, 0.9]
camera:
  id: camera
  pose: {position: [0.85, 0.0, 1.3], orientation: [0.0, 1.0, 0.0, 0.0]}
  fov: [0.9, 0.75]
devices:
  - {id: conveyor, kind: conveyor, target: outfeed}
