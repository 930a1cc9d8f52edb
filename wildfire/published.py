"""The published environment (``wildfire-environment`` 0.2.1) configured like a ``GameConfig``.

For equivalence tests and benchmarks only; it is never a runtime dependency. Install it with
``pip install --no-deps wildfire-environment==0.2.1`` then ``pip install gym==0.26.2``.
Its coordinates count from its wall ring: ours plus ``(1, 1)``, and its size is ``n + 2``.
"""

from __future__ import annotations

from .config import GameConfig
from .layout import WALL_OFFSET as W


def published_env(cfg: GameConfig):
    """A ``wildfire_environment.envs.WildfireEnv`` with the game of ``cfg``."""
    from wildfire_environment.envs import WildfireEnv

    xs = [r.x_range for r in cfg.regions]
    ys = [r.y_range for r in cfg.regions]
    groups = tuple(cfg.teams) if any(len(t) > 1 for t in cfg.teams) else None
    return WildfireEnv(
        alpha=cfg.alpha,
        beta=cfg.beta,
        delta_beta=cfg.delta_beta,
        size=cfg.n + 2 * W,
        num_agents=cfg.n_agents,
        agent_start_positions=tuple((x + W, y + W) for x, y in cfg.agent_starts),
        agent_colors=("red", "blue", "green", "purple", "yellow", "grey")[: max(len(cfg.teams), 2)],
        agent_groups=groups,
        initial_fire_size=cfg.fire_size,
        max_steps=cfg.horizon,
        cooperative_reward=cfg.setting == "mmdp",
        altruism_weight=cfg.altruism_weight,
        log_selfish_region_metrics=True,
        selfish_region_xmin=[a + W for a, _ in xs],
        selfish_region_xmax=[b + W for _, b in xs],
        selfish_region_ymin=[a + W for a, _ in ys],
        selfish_region_ymax=[b + W for _, b in ys],
    )
