# RLlib PPO hyperparameters (Ray RLlib new API stack), one section per env id
# (rl-baselines3-zoo style, as configs/ppo.yaml).  Read by
# `auv-coord train --engine rllib --algo ppo` / auv_coord_env.rl.rllib.training.train_rllib;
# see docs/distributed.md.  Plain YAML only: activation is a name (tanh, relu, elu, ...),
# lr may be "lin_<start>" (RLlib's piecewise-linear schedule to 0 over n_timesteps).
#
# Run keys: n_timesteps, num_env_runners, n_envs, rollout_fragment_length, policies,
# central_critic, env_kwargs, model.  Every other key is a keyword of RLlib's
# PPOConfig.training() from auv_coord_env.rl.rllib.config.TRAINING_KEYS (unknown keys are
# errors).  Time scale: control_dt = 0.05 s, so gamma = 0.995 looks ~200 steps = 10 s ahead.

# Multi-agent env, every agent of every world to RLlib.  One env runner steps n_envs worlds
# in one compiled call (FleetEnvRunner); an env step is one step of one world, i.e. N agent
# steps.  The SB3 section of configs/ppo.yaml collects 16 worlds x 256 steps = 4096 env steps
# per update; this collects num_env_runners x n_envs x rollout_fragment_length = 2 x 8 x 256
# = 4096 as well.
auv_coord_v0:
  n_timesteps: 3.4e7                 # env steps; not tuned or run to the end here (see docs)
  num_env_runners: 2
  n_envs: 8                          # worlds per env runner
  rollout_fragment_length: 256
  policies: shared                   # shared | by_class (leader_aware / follower)
  central_critic: false              # true: MAPPO critic of [global state, own obs]
  env_kwargs:
    initial_depth_range: [2.0, 38.0]   # training diversity; evaluated on the paper depths
    episode_duration: 100.0            # more resets per sample; the time limit is bootstrapped
  model:
    pi_hiddens: [64, 64]
    vf_hiddens: [64, 64]
    activation: tanh
    log_std_init: -1.5                 # initial rudder noise std exp(-1.5) * 15 deg = 3.3 deg
  train_batch_size_per_learner: 4096   # env steps per update (x N agent steps)
  minibatch_size: 2048
  num_epochs: 5
  lr: lin_3e-4
  gamma: 0.995
  lambda_: 0.95
  clip_param: 0.2
  vf_clip_param: 1.0e+6                # no value clipping (as SB3's default clip_range_vf=None)
  entropy_coeff: 0.0
  vf_loss_coeff: 0.5
  grad_clip: 0.5
  use_kl_loss: false                   # plain clipped PPO, as the SB3 runs
