# PPO hyperparameters per env id (RL-Zoo style). Every key of `ppo` goes to
# stable_baselines3.PPO; `env_kwargs` to gymnasium.make; `n_envs` copies run in a vector env.
MeanFieldTangle-v0:
  n_timesteps: 300000
  n_envs: 8
  vec_env: dummy          # the env steps in ~0.1 ms: subprocesses would cost more than they save
  policy: MlpPolicy
  env_kwargs: {}
  policy_kwargs:
    net_arch: [64, 64]
  ppo:
    learning_rate: 3.0e-4
    n_steps: 256
    batch_size: 256
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
  eval_episodes: 100

WormTangle-v0:
  n_timesteps: 100000
  n_envs: 2
  vec_env: subproc
  policy: MlpPolicy
  env_kwargs: {}
  policy_kwargs:
    net_arch: [128, 128]
  ppo:
    learning_rate: 3.0e-4
    n_steps: 512
    batch_size: 128
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
  eval_episodes: 10

WormUntangle-v0:
  n_timesteps: 100000
  n_envs: 2
  vec_env: subproc
  policy: MlpPolicy
  env_kwargs: {}
  policy_kwargs:
    net_arch: [128, 128]
  ppo:
    learning_rate: 3.0e-4
    n_steps: 512
    batch_size: 128
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
  eval_episodes: 10
