"""PettingZoo ``ParallelEnv`` of the UAV wildfire game, over the batched simulator with B = 1.

Agents ``uav_0 .. uav_{N-1}``. Actions ``Discrete(5)``: 0 still, 1 north, 2 east, 3 south,
4 west. Observations ``Box(0, 1, (C * (n+1)^2 + 1,), float32)``: the published env's
ego-centric toroidal grid, channels [healthy, on fire, burnt, wall, other agents in index
order], flattened channel-major, then ``step / horizon``. Rewards: eq. 23 per team (``"mg"``)
or eq. 17 for all (``"mmdp"``). An episode terminates when no tree burns and is truncated at
the horizon.

``reset(seed=..., options={"fire_center": (x, y)})`` starts from that fire (forest
coordinates), ``options={"state": {"trees": ..., "positions": ..., "t": 0}}`` from a full state,
and no options from d0.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .config import GameConfig, fire_center_error
from .render import render_frame
from .scenarios import config_from_dict, load_scenario
from .simulator import BatchedWildfire


class WildfireParallelEnv(ParallelEnv):
    """One wildfire game as a PettingZoo parallel env."""

    metadata = {"render_modes": ["rgb_array"], "name": "wildfire_v0", "is_parallelizable": True}

    def __init__(self, config: GameConfig, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r} is invalid: None or 'rgb_array'")
        self.config = config
        self.render_mode = render_mode
        self.possible_agents = [f"uav_{i}" for i in range(config.n_agents)]
        self.agents: list[str] = []
        self._obs_space = spaces.Box(0.0, 1.0, (config.obs_size,), dtype=np.float32)
        self._act_space = spaces.Discrete(5)
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}
        self.state_space = spaces.Box(0.0, 1.0, (config.state_size,), dtype=np.float32)
        self.sim = BatchedWildfire(config, batch_size=1, autoreset=False)
        # Copies of an env are often made by pickling one (SuperSuit): an unseeded first reset
        # draws fresh entropy, so such copies do not replay one another's episodes.
        self._entropy_pending = True

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self.action_spaces[agent]

    def _obs_dict(self) -> dict[str, np.ndarray]:
        o = self.sim.obs[0]
        return {a: o[i].copy() for i, a in enumerate(self.possible_agents)}

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        if seed is not None or self._entropy_pending:
            self.sim.seed(seed)
            self._entropy_pending = False
        options = dict(options or {})  # other keys are ignored, as the PettingZoo API expects
        if "state" in options:
            st = options["state"]
            self.sim.set_state(None, st["trees"], st["positions"], st.get("t", 0))
        elif options.get("fire_center") is not None:
            err = fire_center_error(self.config, options["fire_center"])
            if err:
                raise ValueError(err)
            self.sim.reset(fire_centers=np.asarray(options["fire_center"]))
        else:
            self.sim.reset()
        self.agents = list(self.possible_agents)
        c = self.sim.counts()[0]
        info = {"healthy": int(c[0]), "on_fire": int(c[1]), "burnt": int(c[2])}
        return self._obs_dict(), {a: dict(info) for a in self.agents}

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions missing for agents {missing}")
        act = np.array([[int(actions[a]) for a in self.possible_agents]], dtype=np.int64)
        r = self.sim.step(act)
        term, trunc = bool(r.terminated[0]), bool(r.truncated[0])
        info: dict[str, Any] = {
            "social_reward": float(r.social_reward[0]),
            "new_fires": int(r.new_fires[0]),
            "new_fires_region": r.new_fires_region[0].tolist(),
            "healthy": int(r.healthy[0]),
            "on_fire": int(r.on_fire[0]),
            "burnt": int(r.burnt[0]),
            "t": int(r.t[0]),
        }
        if term or trunc:
            info["healthy_fraction"] = info["healthy"] / self.config.n**2
        agents = self.possible_agents
        obs = self._obs_dict()
        rewards = {a: float(r.rewards[0, i]) for i, a in enumerate(agents)}
        terminations = {a: term for a in agents}
        truncations = {a: trunc for a in agents}
        infos = {a: dict(info) for a in agents}
        if term or trunc:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Global state: tree one-hot planes, agent planes and ``step / horizon``."""
        return self.sim.global_state()[0]

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        return render_frame(self.config, self.sim.trees[0], self.sim.pos[0])

    def close(self) -> None:
        pass


def parallel_env(
    scenario: str | GameConfig = "scenario1",
    setting: str = "mg",
    render_mode: str | None = None,
    **overrides: Any,
) -> WildfireParallelEnv:
    """The PettingZoo env of a named scenario (or config), in setting ``"mg"`` or ``"mmdp"``."""
    if isinstance(scenario, GameConfig):
        cfg = config_from_dict({**scenario.to_dict(), "setting": setting, **overrides})
    else:
        cfg = load_scenario(scenario, setting=setting, **overrides)
    return WildfireParallelEnv(cfg, render_mode=render_mode)
