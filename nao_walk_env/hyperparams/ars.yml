# RL Zoo hyperparameters for nao-walk, sb3-contrib ARS (installed with the package):
#   python -m rl_zoo3.train --algo ars --env NaoWalkResidual-v1 --gym-packages nao_walk_env \
#     --conf-file $(python -c "import importlib.resources as r; print(r.files('nao_walk_env') / 'hyperparams' / 'ars.yml')")
# ARS starts from the zero policy (zero_policy: True), which on the residual env
# is the base gait exactly; each iteration costs 2 * n_delta episodes (about
# 1 s each at the default 10 s trial).

NaoWalkResidual-v0: &residual
  n_envs: 1
  n_timesteps: !!float 2e6
  policy: 'LinearPolicy'
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 0.02
  delta_std: !!float 0.03
  n_delta: 8
  n_top: 4
  alive_bonus_offset: 0
  zero_policy: True

# Every registered id, from the entries above (tests/test_rl_pipelines.py checks the
# registry against this file, so a new env version cannot miss its hyperparameters).
NaoWalkResidual-v1: *residual
