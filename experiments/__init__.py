"""The benchmark protocol and the ``steer-env`` command line, above the library (``steer_env``),
the controllers that do not learn (``baselines``) and the agents (``agents``): the controller
registry (``controllers``), the grid sweeps and their backends (``grid``), the paper's
reproduction (``paper``), the main job (``reproduce``) with its headline (``headline``,
``results_readme``), the comparison pictures (``compare``) and the command line (``cli``, the
composition root that builds controllers from ``baselines`` and ``agents``).

Floors point down: this package imports the three below it; none of them imports it.
"""
