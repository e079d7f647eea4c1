# The Fig. S10 / S11 transition (issue 11): 30 and 100 worms at Fig. S10's head speed
# (preset paper-s10: q calibrated to v = 160 mm/s, benchmarks/calibrate_speed.py), the authors'
# model (fidelity paper), 3 seeds, to alpha t = 300. T_c^e is the mean of T_c over alpha t > 200
# (eq. 18); T_f is read at alpha t = 200 (eq. 20); each point also records its head speed.
# Cost on one core of the 2-core dev box: about 1 min a 30-worm point, 6-7 min a 100-worm point
# (about 3 CPU-hours in all); a rerun computes only the points without a result.
#   wormenv sweep wormenv/sweep/examples/fig_s10_s11.yaml --out sweeps/s10_s11
#   wormenv sweep report sweeps/s10_s11
kind: simulate
name: fig_s10_s11
fixed:
  preset: paper-s10
  fidelity: paper
  t_alpha: 300
  sample_alpha_t: 0.5
  measures: [tc_t, tc_e, tf, head_speed]
grid:
  ic: [30_worms, 100_worms]
  gamma: [0.05, 0.1, 0.2, 0.35, 0.5, 0.7, 1.0, 2.0]
  seed: [0, 1, 2]
retries: 1
