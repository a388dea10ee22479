name: bin_picking
description: >-
  Bin picking (the IDE's default program) over randomised bins: 8 to 20 parts (the tray holds 20) of two kinds
  in any mix, dropped anywhere in the bin or piled in its middle, perception pose noise up
  to 2 mm and 0.6°, parts missed or seen where there are none, a camera that now and then
  fails an image, suction that loses a part, and the speed slider anywhere from 50 %.
program: bin_picking
cell: ur5_bin
scene: bin_parts
runs: 200
seed: 1
run: {time_scale: 0, preplan: false, max_steps: 20000, timeout_s: 300}
vary:
  parts:
    - spawn: 0
      count: {int: [8, 20]}
      mix: {part_a: 1, part_b: 1}
      margin: {uniform: [0.005, 0.03]}
  pose_noise_position: {uniform: [0.0, 0.002]}
  pose_noise_angle: {uniform: [0.0, 0.01]}
  miss_probability: {uniform: [0.0, 0.05]}
  false_detection_rate: {uniform: [0.0, 0.2]}
  slip_probability: {uniform: [0.0, 0.05]}
  robot_speed: {choice: [0.5, 0.75, 1.0]}
  faults:
    - service: camera
      method: capture
      error_probability: {uniform: [0.0, 0.02]}
expect:
  success: all_placed
  min_success_rate: 0.99
  statement: >-
    At least 99 % of runs finish with every part placed, under pose noise up to 2 mm,
    misses, false detections, camera errors and lost parts.
