name: mixed_case_palletizing
description: >-
  Mixed-case palletising over randomised infeeds: one or two rounds of the six-case
  sequence, perception pose noise up to 2 mm and 0.6°, a conveyor that now and then fails
  to advance.
program: mixed_case_palletizing
cell: ur10_palletizing
scene: mixed_cases
runs: 100
seed: 7
run: {time_scale: 0, preplan: false, max_steps: 20000, timeout_s: 300}
vary:
  parts:
    - {spawn: 0, repeat: {int: [1, 2]}}
  pose_noise_position: {uniform: [0.0, 0.002]}
  pose_noise_angle: {uniform: [0.0, 0.01]}
  faults:
    - service: conveyor
      method: advance
      error_probability: {uniform: [0.0, 0.02]}
expect:
  success: all_placed
  min_success_rate: 0.95
  statement: >-
    At least 95 % of runs stack every case that arrives.
