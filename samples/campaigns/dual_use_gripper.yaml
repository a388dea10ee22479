name: dual_use_gripper
description: >-
  Dual-use gripper over randomised mixed bins: 2 to 5 plates (suction only) and 4 to 8 pegs
  (jaw only), pose noise up to 2 mm and 0.6°, the speed slider at 50 to 100 %.
program: dual_use_gripper
cell: ur5_dual_tool
scene: bin_mixed
runs: 200
seed: 4
run: {time_scale: 0, preplan: false, max_steps: 20000, timeout_s: 300}
vary:
  parts:
    - {spawn: 0, count: {int: [2, 5]}}
    - {spawn: 1, count: {int: [4, 8]}}
  pose_noise_position: {uniform: [0.0, 0.002]}
  pose_noise_angle: {uniform: [0.0, 0.01]}
  robot_speed: {uniform: [0.5, 1.0]}
expect:
  success: all_placed
  min_success_rate: 0.99
  statement: >-
    At least 99 % of runs place every plate with the suction cup and every peg with the jaw.
