kind: simulate
name: fig_s10_s11
fixed:
  preset: paper-s10
  fidelity: paper
  t_alpha: 300
  sample_alpha_t: 0.5
  measures:
  - tc_t
  - tc_e
  - tf
  - head_speed
grid:
  ic:
  - 30_worms
  - 100_worms
  seed:
  - 0
  - 1
  - 2
  gamma:
  - 0.05
  - 0.1
  - 0.2
  - 0.35
  - 0.5
  - 0.7
  - 1.0
  - 2.0
retries: 1
