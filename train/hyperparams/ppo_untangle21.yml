# The 21-worm untangling task as a named set: worm_tangle_v0 (every worm an agent, one shared
# policy) started in the authors' 21-worm tangle at the fast preset, the team's success rule
# `untangled` (T_c below the paper's untangled band, 1.3), against every worm on gamma = 0.2.
#   python -m train.ppo --env worm_tangle_v0 --hyperparams train/hyperparams/ppo_untangle21.yml
# Same schema as ppo.yml (RL Zoo's flat block, the project's extras under `wormenv:`); Zoo does
# not train PettingZoo envs, so only train.ppo reads this file. Why this task: with every worm
# on the gait, gamma = 0.2 gets the tangle below T_c = 1.3 and gamma = 2 mostly does not within
# alpha t = 300 (docs/training.md, `python -m train.untangle_scan`), while in WormUntangle-v0
# the one agent among 20 scripted worms moved nothing (every worm out in about a second).
worm_tangle_v0:
  n_timesteps: 2000000      # agent-steps: 21 per control step (about 48 episodes at most)
  policy: MlpPolicy
  n_envs: 1                 # one copy of the 21-worm env: 21 sub-envs
  normalize: true
  policy_kwargs:
    net_arch: [128, 128]
  env_kwargs:
    ic: 21_worms_tangled_IC
    n_worms: null           # from the ic
    task: untangle
    success: untangled
    preset: paper-fast
    gamma: 0.2              # the gait of any worm left without an action, and the preset's
  learning_rate: 3.0e-4
  n_steps: 128              # per sub-env: 21 x 128 = 2688 agent-steps per update
  batch_size: 384
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0

wormenv:
  worm_tangle_v0:
    multi_agent: true
    vec_env: dummy
    eval_freq: 105000       # agent-steps (5000 control steps)
    eval_episodes: 1        # a 21-worm episode is up to 2000 control steps (~20 s of a core)
    final_eval_episodes: 5
    checkpoint_freq: 21000  # agent-steps (1000 control steps)
    gammas: [0.2, 2.0]
