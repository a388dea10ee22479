name: multi_pick_depalletizing
description: >-
  Multi-pick depalletising over randomised pallets: one to three layers of 3 × 3 cases,
  perception pose noise up to 2 mm, cases missed now and then, a zone that loses its case.
program: multi_pick_depalletizing
cell: ur10_depalletizing
scene: pallet_layers
runs: 100
seed: 8
run: {time_scale: 0, preplan: false, max_steps: 20000, timeout_s: 300}
vary:
  parts:
    - {spawn: 0, layers: {int: [1, 3]}}
  pose_noise_position: {uniform: [0.0, 0.002]}
  miss_probability: {uniform: [0.0, 0.05]}
  slip_probability: {uniform: [0.0, 0.02]}
expect:
  success: all_placed
  min_success_rate: 0.95
  statement: >-
    At least 95 % of runs empty the pallet onto the belt.
