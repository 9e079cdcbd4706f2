"""Controllers that do not learn: the paper's parametric steering signals and their optimiser,
and a closed-loop preview driver. They use ``steer_env``; ``steer_env`` never imports them."""
