# Part of the Fig. S10 / S11 sweep: 30 worms, paper-slow (R ~ 2.2; fig_s10_s11.yaml has the
# calibrated 160 mm/s), the authors' model
# (fidelity paper), to alpha t = 300; T_c^e is the mean of T_c over alpha t > 200 (eq. 18),
# T_f is read at alpha t = 200 (eq. 20).
kind: simulate
name: fig_s11_30worms
fixed:
  preset: paper-slow
  ic: 30_worms
  fidelity: paper
  t_alpha: 300
  sample_alpha_t: 0.5
  measures: [tc_t, tc_e, tf, head_speed]
grid:                     # first run: gamma [0.125, 1.0]; the rerun computed only the new gammas
  gamma: [0.125, 0.25, 0.5, 1.0, 2.0]
  seed: [0, 1]
retries: 1
