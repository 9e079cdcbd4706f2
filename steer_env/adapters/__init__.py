"""The envs in other frameworks' shapes: a stable-baselines3 ``VecEnv`` over one core
(``sb3``, imports stable-baselines3) and Ray RLlib's env creators (``rllib``, imports Ray when
called). Nothing here is imported by ``import steer_env``.
"""
