"""Pictures of runs: what one instant shows (``frames``, no pygame), the top-down renderer of
the envs and ``steer-env render`` (``topdown``, pygame and highway-env's graphics) and the
matplotlib figures of runs (``figures``). Nothing here is imported by ``import steer_env``.
"""
