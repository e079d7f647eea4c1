kind: simulate
name: fig_s10_tight_probe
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
  - 30_worms_tight
  gamma:
  - 1.0
  - 0.125
  seed:
  - 0
retries: 0
