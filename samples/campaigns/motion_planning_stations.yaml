name: motion_planning_stations
description: >-
  Geometric motion planning over randomised station loads: 1 to 4 blocks carried over the
  screen, perception pose noise up to 2 mm.
program: motion_planning_stations
cell: ur5_stations
scene: stations
runs: 100
seed: 6
run: {time_scale: 0, preplan: false, max_steps: 20000, timeout_s: 300}
vary:
  parts:
    - {spawn: 0, count: {int: [1, 4]}}
  pose_noise_position: {uniform: [0.0, 0.002]}
expect:
  success: all_placed
  min_success_rate: 0.95
  statement: >-
    At least 95 % of runs carry every block over the screen (RRTConnect within the
    planning budget, shortcut).
