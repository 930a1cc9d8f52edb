"""The UAV wildfire Markov game of Parikh et al.: config, scenarios, batched simulator, PettingZoo env."""

from .config import ConfigError, GameConfig, Region, Wind
from .scenarios import config_from_dict, load_scenario, scenario_names
from .simulator import BatchedWildfire, StepResult
from .states import GameStates

__all__ = [
    "BatchedWildfire",
    "ConfigError",
    "GameConfig",
    "GameStates",
    "Region",
    "StepResult",
    "Wind",
    "config_from_dict",
    "load_scenario",
    "scenario_names",
]

from .env import WildfireParallelEnv, parallel_env  # noqa: E402
from .render import record_episode_gif, render_frame, save_gif  # noqa: E402

__all__ += ["WildfireParallelEnv", "parallel_env", "record_episode_gif", "render_frame", "save_gif"]
