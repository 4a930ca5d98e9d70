# RL Zoo hyperparameters for nao-walk (installed with the package):
#   python -m rl_zoo3.train --algo ppo --env NaoWalkResidual-v1 --gym-packages nao_walk_env \
#     --conf-file $(python -c "import importlib.resources as r; print(r.files('nao_walk_env') / 'hyperparams' / 'ppo.yml')")
# Sized for a 2-core machine: two envs (add --vec-env subproc to run them in parallel).

# One step = one whole 10 s trial: gamma 0 (the advantage is r - V(s)),
# small rollouts (n_envs * n_steps = 64 trials per update).
NaoWalk-v0: &one_step
  n_envs: 2
  n_timesteps: 3000
  policy: 'MlpPolicy'
  n_steps: 32
  batch_size: 32
  n_epochs: 10
  gamma: 0.0
  gae_lambda: 1.0
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-1, net_arch=dict(pi=[64, 64], vf=[64, 64]))"

# One step = one 20 ms control cycle, 500 per 10 s episode.
NaoWalkResidual-v0: &residual
  normalize: true
  n_envs: 2
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
  vf_coef: 0.5
  policy_kwargs: "dict(log_std_init=-1,
                       ortho_init=False,
                       activation_fn=nn.Tanh,
                       net_arch=dict(pi=[128, 128], vf=[128, 128])
                       )"

# Every registered id, from the entries above (tests/test_rl_pipelines.py checks the
# registry against this file, so a new env version cannot miss its hyperparameters).
NaoWalk-v1: *one_step
NaoWalkResidual-v1: *residual
