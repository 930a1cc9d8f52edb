"""Training callbacks: wildfire episode statistics to TensorBoard, checkpoints, greedy-free evaluation.

Tags: ``wildfire/healthy_fraction`` (n_0,H / n^2, mean of the last 100 game episodes, as Fig. 4),
``wildfire/burnt``, ``wildfire/ep_length``, ``wildfire/return_agent{i}`` (mean of the last 100
episodes of agent i), and ``eval/healthy_fraction``, ``eval/social_return`` from evaluations.
The x axis is SB3's timestep count of the logging learner: agent-steps for a shared learner,
game-steps for a central one and for separate learners (logged at learner 0, one slot per game);
``evaluation.report.learning_curves`` rescales every run to agent-steps.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

TAG_HEALTHY = "wildfire/healthy_fraction"
TAG_BURNT = "wildfire/burnt"
TAG_LENGTH = "wildfire/ep_length"
TAG_RETURN = "wildfire/return_agent{}"


class WildfireStatsCallback(BaseCallback):
    """Collects finished episodes from step infos (slot ``g * slots_per_game + j``) and logs means.

    ``slots_per_game`` is N for per-agent slots (agent = slot mod N) and 1 for a central learner,
    whose one return is every agent's (the shared social reward).
    """

    def __init__(self, n_agents: int, slots_per_game: int, window: int = 100, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.n_agents, self.slots_per_game = n_agents, slots_per_game
        self.healthy: deque = deque(maxlen=window)
        self.burnt: deque = deque(maxlen=window)
        self.length: deque = deque(maxlen=window)
        self.returns = [deque(maxlen=window) for _ in range(n_agents)]
        self.n_episodes = 0

    def _on_step(self) -> bool:
        for k, info in enumerate(self.locals.get("infos", ())):
            ep = info.get("episode")
            if ep is None:
                continue
            j = k % self.slots_per_game
            if self.slots_per_game == 1:
                for q in self.returns:
                    q.append(float(ep["r"]))
            else:
                self.returns[j].append(float(ep["r"]))
            if j == 0:
                self.n_episodes += 1
                self.healthy.append(float(ep.get("healthy_fraction", info.get("healthy_fraction", np.nan))))
                self.burnt.append(float(ep.get("burnt", info.get("burnt", np.nan))))
                self.length.append(float(ep["l"]))
        return True

    def state_dict(self) -> dict:
        """The running windows and episode count, JSON-able (saved with every checkpoint, so a
        resumed run's first logged means still cover the last 100 episodes)."""
        return {
            "healthy": list(self.healthy),
            "burnt": list(self.burnt),
            "length": list(self.length),
            "returns": [list(q) for q in self.returns],
            "n_episodes": self.n_episodes,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore ``state_dict()``; windows keep their length limit."""
        for name in ("healthy", "burnt", "length"):
            q = getattr(self, name)
            q.clear()
            q.extend(float(v) for v in state.get(name, ()))
        for q, vals in zip(self.returns, state.get("returns", ()), strict=False):
            q.clear()
            q.extend(float(v) for v in vals)
        self.n_episodes = int(state.get("n_episodes", 0))

    def record(self) -> None:
        """Put the running means into the logger (dumped with SB3's next dump)."""
        if not self.healthy:
            return
        self.logger.record(TAG_HEALTHY, float(np.mean(self.healthy)))
        self.logger.record(TAG_BURNT, float(np.mean(self.burnt)))
        self.logger.record(TAG_LENGTH, float(np.mean(self.length)))
        for i, q in enumerate(self.returns):
            if q:
                self.logger.record(TAG_RETURN.format(i), float(np.mean(q)))
        self.logger.record("wildfire/episodes", self.n_episodes)

    def _on_rollout_end(self) -> None:
        self.record()


class PeriodicCallback(BaseCallback):
    """Calls ``fn(agent_steps)`` every ``freq`` agent-steps (checkpoints, evaluation).

    ``between_updates``: only when a rollout starts, so after the PPO update of every step counted.
    A checkpoint needs this: one taken mid-rollout holds weights that never learnt from the steps
    it counts, and a resume from it would skip that update."""

    def __init__(
        self,
        freq: int,
        agent_steps: Callable[[], int],
        fn: Callable[[int], None],
        between_updates: bool = False,
    ) -> None:
        super().__init__(0)
        self.freq, self.agent_steps, self.fn, self.between_updates = (
            int(freq),
            agent_steps,
            fn,
            between_updates,
        )
        self._next: int | None = None

    def _maybe_call(self) -> None:
        steps = self.agent_steps()
        if self._next is None:
            self._next = (steps // self.freq + 1) * self.freq
        if steps >= self._next:
            self.fn(steps)
            self._next = (steps // self.freq + 1) * self.freq

    def _on_rollout_start(self) -> None:
        if self.between_updates:
            self._maybe_call()

    def _on_step(self) -> bool:
        if not self.between_updates:
            self._maybe_call()
        return True


def evaluate_healthy(policy, config, n_games: int = 64, seed: int = 0) -> dict[str, float]:
    """Mean final healthy fraction and discounted social return of a joint policy over d0."""
    from wildfire import BatchedWildfire

    sim = BatchedWildfire(config, n_games, seed=seed, autoreset=False)
    rng = np.random.default_rng(seed)
    ret = np.zeros(n_games)
    disc = 1.0
    for _ in range(config.horizon):
        if not sim.live.any():
            break
        r = sim.step(policy.act(sim, rng))
        ret += disc * r.social_reward
        disc *= config.gamma
    return {
        "healthy_fraction": float(sim.counts()[:, 0].mean() / config.n**2),
        "social_return": float(ret.mean()),
    }


class ProgressBarCallback(BaseCallback):
    """A tqdm bar of agent-steps (SB3's own ``progress_bar`` needs ``rich``, not a dependency)."""

    def __init__(self, total: int, agent_steps: Callable[[], int], desc: str = "train") -> None:
        super().__init__(0)
        self.total, self.agent_steps, self.desc = int(total), agent_steps, desc
        self.bar = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(
            total=self.total,
            initial=min(self.agent_steps(), self.total),
            desc=self.desc,
            unit="step",
            unit_scale=True,
            dynamic_ncols=True,
        )

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.n = min(self.agent_steps(), self.total)
            self.bar.refresh()
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
