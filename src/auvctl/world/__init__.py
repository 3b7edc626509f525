"""What the AUV swims in: the workspace, currents, obstacles and scenarios."""

from auvctl.world.currents import (
    CURRENT_NAMES,
    CurrentModel,
    CurrentSpec,
    GriddedCurrent,
    SyntheticCurrent,
    SyntheticCurrentConfig,
    UniformCurrent,
    make_current,
)
from auvctl.world.geometry import Box
from auvctl.world.netcdf import CurrentFileError, CurrentGrid, load_current_grid
from auvctl.world.obstacles import ObstacleField
from auvctl.world.scenarios import (
    SCENARIOS,
    Episode,
    ObstacleConfig,
    Scenario,
    generate_episode,
    get_scenario,
)

__all__ = [
    "CURRENT_NAMES",
    "SCENARIOS",
    "Box",
    "CurrentFileError",
    "CurrentGrid",
    "CurrentModel",
    "CurrentSpec",
    "Episode",
    "GriddedCurrent",
    "ObstacleConfig",
    "ObstacleField",
    "Scenario",
    "SyntheticCurrent",
    "SyntheticCurrentConfig",
    "UniformCurrent",
    "generate_episode",
    "get_scenario",
    "load_current_grid",
    "make_current",
]
