"""Reinforcement learning on steer-env with stable-baselines3 (optional extra ``rl``)."""
