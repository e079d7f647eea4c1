# PPO hyperparameters per env id, in RL Baselines3 Zoo's own schema, so Zoo reads this file:
#   python -m rl_zoo3.train --algo ppo --env WormTangle-v0 --gym-packages wormenv \
#       --conf-file train/hyperparams/ppo.yml --num-threads 1
# (Zoo knows only SB3's DummyVecEnv / SubprocVecEnv: it runs n_envs single envs; train.ppo can
# step them as one batch instead, `vec_env: batched` below.)
# Zoo's keys: n_timesteps, policy, n_envs, normalize, policy_kwargs, env_kwargs; every other key
# of an env's block goes to stable_baselines3.PPO. The project's extras (vector-env class,
# batched-env threads, evaluation and checkpoint frequencies, gaits compared with) are in the
# `wormenv:` block at the end, which Zoo never looks up (it is not an env id); train.ppo merges
# them in.
MeanFieldTangle-v0:
  n_timesteps: 300000
  policy: MlpPolicy
  n_envs: 8
  normalize: false          # observations are O(1) by construction; the count reward is 0/1
  policy_kwargs:
    net_arch: [64, 64]
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0

WormTangle-v0:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 16                # train.ppo steps them as one batch (vec_env: batched, below)
  normalize: true           # VecNormalize: observations and rewards
  policy_kwargs:
    net_arch: [128, 128]
  learning_rate: 3.0e-4
  n_steps: 128              # 16 x 128 = 2048 env steps per update
  batch_size: 256
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0

WormUntangle-v0:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 2
  normalize: true
  policy_kwargs:
    net_arch: [128, 128]
  learning_rate: 3.0e-4
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0

# The PettingZoo env (every worm an agent, one shared policy); trained by train.ppo only
# (Zoo does not know PettingZoo envs and never reads this block).
worm_tangle_v0:
  n_timesteps: 500000
  policy: MlpPolicy
  n_envs: 1                 # copies of the 8-worm env: 8 sub-envs each
  normalize: true
  policy_kwargs:
    net_arch: [128, 128]
  learning_rate: 3.0e-4
  n_steps: 256              # per sub-env: 2048 steps per update with 8 worms
  batch_size: 256
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0

wormenv:
  MeanFieldTangle-v0:
    vec_env: dummy          # a step is ~0.1 ms: subprocesses would cost more than they save
    eval_freq: 20000
    eval_episodes: 50
    final_eval_episodes: 100
    checkpoint_freq: 50000
    gammas: [0.1, 2.0, 10000.0]
  WormTangle-v0:
    vec_env: batched        # the 16 worlds in one compiled batch (wormenv.envs.vector)
    threads: 1              # one core per training process on the shared 2-core box
    eval_freq: 100000
    eval_episodes: 5
    final_eval_episodes: 10
    checkpoint_freq: 50000
    gammas: [0.1, 2.0]
  WormUntangle-v0:
    vec_env: subproc
    eval_freq: 20000
    eval_episodes: 3
    final_eval_episodes: 5
    checkpoint_freq: 10000
    gammas: [0.1, 0.2, 2.0]
  worm_tangle_v0:
    multi_agent: true
    vec_env: dummy
    eval_freq: 40000
    eval_episodes: 2
    final_eval_episodes: 5
    checkpoint_freq: 20000
    gammas: [0.1, 2.0]
