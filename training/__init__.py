"""Training learned players against the analytic pursuer and each other (stable-baselines3)."""

from corner_env import __version__

__all__ = ["__version__"]
