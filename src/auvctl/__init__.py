"""auvctl: compare AUV controllers on 3D dynamic obstacle avoidance in ocean currents."""

from auvctl._version import __version__

__all__ = ["__version__"]


def _register_envs() -> None:
    """Register ``auvctl/AUVAvoid-v0`` with gymnasium (cheap: nothing is built here)."""
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return
    if "auvctl/AUVAvoid-v0" not in gymnasium.registry:
        gymnasium.register(
            id="auvctl/AUVAvoid-v0",
            entry_point="auvctl.env.gym_env:AUVAvoidEnv",
            vector_entry_point="auvctl.env.vector:AUVAvoidVectorEnv",
        )


_register_envs()
