name: planning_failure_recovery
description: >-
  Recovery from planning failure over randomised tangled bins: 8 to 16 parts, up to 5 of
  them leaning against the walls with their grasp face turned away, pose noise up to 2 mm,
  and a vibrator that now and then fails to start.
program: planning_failure_recovery
cell: ur5_bin
scene: bin_tangled
runs: 200
seed: 3
run: {time_scale: 0, preplan: false, max_steps: 20000, timeout_s: 300}
vary:
  parts:
    - spawn: 0
      count: {int: [8, 16]}
      leaning: {int: [0, 5]}
  pose_noise_position: {uniform: [0.0, 0.002]}
  faults:
    - service: vibrator
      method: start
      error_probability: {uniform: [0.0, 0.05]}
expect:
  success: all_placed
  min_success_rate: 0.95
  statement: >-
    At least 95 % of runs arrange every part (shaking free the leaning ones), also when the
    vibrator fails now and then.
