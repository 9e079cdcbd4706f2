import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

try:  # property tests check values, not speed: no per-example deadline (it flakes on a loaded CI)
    from hypothesis import settings

    settings.register_profile("steer_env", deadline=None)
    settings.load_profile("steer_env")
except ImportError:
    pass
