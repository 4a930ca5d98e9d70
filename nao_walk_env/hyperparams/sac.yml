# RL Zoo hyperparameters for nao-walk (installed with the package):
#   python -m rl_zoo3.train --algo sac --env NaoWalkResidual-v1 --gym-packages nao_walk_env \
#     --conf-file $(python -c "import importlib.resources as r; print(r.files('nao_walk_env') / 'hyperparams' / 'sac.yml')")
# Sized for a 2-core machine: one env, about one gradient step per env step.

# One step = one whole 10 s trial (about 1 s of wall time): gamma 0, the
# critic fits the reward surface of the 17 gait parameters.
NaoWalk-v0: &one_step
  n_timesteps: 3000
  policy: 'MlpPolicy'
  learning_starts: 100
  buffer_size: 100000
  batch_size: 256
  gamma: 0.0
  train_freq: 1
  gradient_steps: 1
  learning_rate: !!float 3e-4
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[256, 256])"

# One step = one 20 ms control cycle, 500 per 10 s episode; a zero action walks
# the base gait.
NaoWalkResidual-v0: &residual
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_starts: 5000
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  tau: 0.02
  train_freq: 8
  gradient_steps: 8
  learning_rate: !!float 3e-4
  ent_coef: 'auto'
  policy_kwargs: "dict(log_std_init=-3, net_arch=[256, 256])"

# Every registered id, from the entries above (tests/test_rl_pipelines.py checks the
# registry against this file, so a new env version cannot miss its hyperparameters).
NaoWalk-v1: *one_step
NaoWalkResidual-v1: *residual
