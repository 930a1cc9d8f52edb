"""RGB frames of a game (trees by state, agents, selfish regions in team colours) and GIFs."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from .config import GameConfig
from .files import atomic_write

# healthy, fire, burnt: bluish green, yellow, near black (Okabe-Ito hues), told apart also with
# red-green colour blindness (the simulated deuteranope and protanope views keep them distinct)
TREE_COLOURS = np.array([[0, 158, 115], [255, 220, 50], [25, 20, 20]], dtype=np.uint8)
WALL_COLOUR = np.array([128, 128, 128], dtype=np.uint8)
# team colours (matplotlib's tab10 order), the one palette of every picture: frames, GIFs, figures
TEAM_COLOURS_HEX = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2")
TEAM_COLOURS = np.array(
    [[int(h[i : i + 2], 16) for i in (1, 3, 5)] for h in TEAM_COLOURS_HEX], dtype=np.uint8
)


def team_colour(k: int) -> np.ndarray:
    """RGB colour of team ``k`` (cycled)."""
    return TEAM_COLOURS[k % len(TEAM_COLOURS)]


def team_colour_hex(k: int) -> str:
    """``#rrggbb`` colour of team ``k`` (cycled), for matplotlib."""
    return TEAM_COLOURS_HEX[k % len(TEAM_COLOURS_HEX)]


def render_frame(cfg: GameConfig, trees: np.ndarray, pos: np.ndarray, tile: int = 16) -> np.ndarray:
    """One ``(H, W, 3)`` uint8 frame: the walled forest, region outlines, agents as discs."""
    n = cfg.n
    size = (n + 2) * tile
    img = np.empty((size, size, 3), dtype=np.uint8)
    img[:] = WALL_COLOUR
    cells = TREE_COLOURS[np.asarray(trees)]  # (n, n, 3), [y, x]
    img[tile : (n + 1) * tile, tile : (n + 1) * tile] = np.repeat(np.repeat(cells, tile, 0), tile, 1)
    # thin grid lines
    for k in range(1, n + 2):
        img[k * tile, tile : (n + 1) * tile] //= 2
        img[tile : (n + 1) * tile, k * tile] //= 2
    # region outlines, two pixels wide
    for k, r in enumerate(cfg.regions):
        (x0, x1), (y0, y1) = r.x_range, r.y_range
        top, left = (y0 + 1) * tile, (x0 + 1) * tile
        bottom, right = (y1 + 2) * tile - 1, (x1 + 2) * tile - 1
        c = team_colour(k)
        img[top : top + 2, left : right + 1] = c
        img[bottom - 1 : bottom + 1, left : right + 1] = c
        img[top : bottom + 1, left : left + 2] = c
        img[top : bottom + 1, right - 1 : right + 1] = c
    # agents: discs in their team's colour with a white rim
    yy, xx = np.mgrid[0:tile, 0:tile]
    d2 = (yy - (tile - 1) / 2) ** 2 + (xx - (tile - 1) / 2) ** 2
    rim, disc = d2 <= (0.42 * tile) ** 2, d2 <= (0.32 * tile) ** 2
    team = cfg.agent_team
    for a, (x, y) in enumerate(np.asarray(pos)):
        block = img[(y + 1) * tile : (y + 2) * tile, (x + 1) * tile : (x + 2) * tile]
        block[rim] = 255
        block[disc] = team_colour(team[a])
    return img


def save_gif(frames: Sequence[np.ndarray], path: str | Path, fps: int = 8) -> Path:
    """Write frames as an animated GIF (atomically: a temporary file renamed into place)."""
    import imageio.v3 as iio

    stack = np.stack(list(frames))
    return atomic_write(
        path, lambda tmp: iio.imwrite(tmp, stack, extension=".gif", duration=1000 / fps, loop=0)
    )


def record_episode_gif(
    env,
    policy: Callable[[dict], dict] | None = None,
    path: str | Path = "episode.gif",
    seed: int | None = None,
    options: dict | None = None,
    fps: int = 8,
) -> Path:
    """Play one episode of a ``parallel_env(render_mode="rgb_array")`` and write it as a GIF.

    ``policy`` maps the observation dict to an action dict; default: uniform random actions.
    """
    obs, _ = env.reset(seed=seed, options=options)
    frames = [env.render()]
    while env.agents:
        if policy is None:
            actions = {a: env.action_space(a).sample() for a in env.agents}
        else:
            actions = policy(obs)
        obs, *_ = env.step(actions)
        frames.append(env.render())
    return save_gif(frames, path, fps=fps)
