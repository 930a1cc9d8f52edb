"""The sPoA predictor's network and its files: a small CNN (an ensemble of a few, averaged) from
state planes to V_MG, V_MMDP and sPoA, saved as ``predictor.safetensors`` (member k's tensors
under ``<k>.``) + ``predictor.json`` (weights and config, no pickle).

Outputs (three heads of one trunk): ``V_MG / R`` and ``V_MMDP / R`` with ``R`` the game's return
range (``hoeffding.return_range``), and ``log sPoA``; the predicted sPoA is the exponential of the
last head (not the ratio of the two values, which explodes where V_MMDP is near 0).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from torch import nn

from wildfire import GameConfig, GameStates, config_from_dict
from wildfire.files import atomic_write, atomic_write_text, read_json

from ..montecarlo.hoeffding import return_range
from ..states.features import n_planes, state_planes

PREDICTOR_FORMAT = "wildfire-spoa/spoa-predictor-v1"
WEIGHTS, CONFIG = "predictor.safetensors", "predictor.json"


@contextmanager
def flush_denormals() -> Iterator[None]:
    """Subnormal floats read and written as zero inside the block (torch's default is restored
    after): training can leave many weights (and Adam moments) subnormal, and CPU arithmetic on
    them is many times slower (``benchmarks/predictor_fit_speed.py``, ``predictor_speed.py``)."""
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


class SpoaNet(nn.Module):
    """Conv 3x3 (C -> c1), conv 3x3 (c1 -> c2), a stride-2 conv, dropout (training only), then a
    hidden layer and 3 heads."""

    def __init__(
        self, planes: int, side: int, c1: int = 16, c2: int = 32, hidden: int = 64, dropout: float = 0.0
    ) -> None:
        super().__init__()
        self.trunk = nn.Sequential(
            nn.Conv2d(planes, c1, 3, padding=1), nn.ReLU(),
            nn.Conv2d(c1, c2, 3, padding=1), nn.ReLU(),
            nn.Conv2d(c2, c2, 3, stride=2, padding=1), nn.ReLU(),
            nn.Flatten(), nn.Dropout(dropout),
        )  # fmt: skip
        reduced = (side + 1) // 2
        self.head = nn.Sequential(nn.Linear(c2 * reduced * reduced, hidden), nn.ReLU(), nn.Linear(hidden, 3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.trunk(x))


class SpoaPredictor:
    """A fitted predictor: ``predict(states)`` gives V_MG, V_MMDP and sPoA per state (the mean of
    its members' outputs)."""

    def __init__(self, nets: list[SpoaNet], cfg: GameConfig, config: dict) -> None:
        self.nets, self.cfg, self.config = [n.eval() for n in nets], cfg, config

    @property
    def epoa(self) -> float:
        """The ePoA the predictor's critical calls are made against."""
        return float(self.config["epoa"])

    def raw(self, planes: np.ndarray, batch: int = 4096) -> np.ndarray:
        """(K, 3) network outputs for (K, C, n, n) planes."""
        with flush_denormals():
            return self._raw(planes, batch)

    def _raw(self, planes: np.ndarray, batch: int) -> np.ndarray:
        outs = []
        with torch.inference_mode():
            for b0 in range(0, len(planes), batch):
                x = torch.from_numpy(planes[b0 : b0 + batch])
                outs.append(torch.stack([n(x) for n in self.nets]).mean(dim=0).numpy())
        return np.concatenate(outs) if outs else np.zeros((0, 3), np.float32)

    def predict(self, states: GameStates) -> dict[str, np.ndarray]:
        """``{"v_mg", "v_mmdp", "spoa"}`` arrays of shape (K,) for K states of this game."""
        out = self.raw(state_planes(self.cfg, states)).astype(np.float64)
        r = return_range(self.cfg)
        return {"v_mg": out[:, 0] * r, "v_mmdp": out[:, 1] * r, "spoa": np.exp(out[:, 2])}


def save_predictor(folder: Path, nets: list[SpoaNet], cfg: GameConfig, config: dict) -> Path:
    """Write the members' weights (safetensors) and ``predictor.json`` atomically."""
    from safetensors.torch import save_file

    folder.mkdir(parents=True, exist_ok=True)
    tensors = {
        f"{k}.{name}": v.detach().contiguous()
        for k, n in enumerate(nets)
        for name, v in n.state_dict().items()
    }
    atomic_write(folder / WEIGHTS, lambda tmp: save_file(tensors, str(tmp)), suffix=".safetensors")
    full = {"format": PREDICTOR_FORMAT, "game": cfg.to_dict(), **config, "ensemble": len(nets)}
    atomic_write_text(folder / CONFIG, json.dumps(full, indent=2, allow_nan=False))
    return folder


def build_net(cfg: GameConfig, arch: dict) -> SpoaNet:
    """The network of ``arch`` (``c1``, ``c2``, ``hidden``, ``dropout``: 0 when absent) for this
    game's planes."""
    return SpoaNet(
        n_planes(cfg),
        cfg.n,
        int(arch["c1"]),
        int(arch["c2"]),
        int(arch["hidden"]),
        float(arch.get("dropout", 0.0)),
    )


def load_predictor(folder: str | Path) -> SpoaPredictor:
    """A predictor from ``save_predictor``'s files (safetensors: tensors only, nothing unpickled)."""
    folder = Path(folder)
    for f in (CONFIG, WEIGHTS):
        if not (folder / f).exists():
            raise FileNotFoundError(f"{folder} is not a predictor folder: it has no {f}")
    config = read_json(folder / CONFIG)
    if not isinstance(config, dict) or config.get("format") != PREDICTOR_FORMAT:
        got = config.get("format") if isinstance(config, dict) else type(config).__name__
        raise ValueError(f"{folder / CONFIG}: format = {got!r}, expected {PREDICTOR_FORMAT!r}")
    cfg = config_from_dict(config["game"])
    return SpoaPredictor(_members(folder / WEIGHTS, cfg, config), cfg, config)


def _members(path: Path, cfg: GameConfig, config: dict) -> list[SpoaNet]:
    """The ensemble's networks from ``predictor.safetensors``; a folder, a truncated or foreign
    file, or tensors of other shapes than ``predictor.json``'s arch is an error naming the file."""
    from safetensors.torch import load_file

    if not path.is_file():
        raise ValueError(f"{path} is a folder, not the predictor's weights file")
    try:
        tensors = load_file(str(path))
    except Exception as e:  # safetensors raises its own error type for corrupt files
        raise ValueError(f"{path} is corrupt ({type(e).__name__}: {e})") from None
    nets = []
    for k in range(int(config["ensemble"])):
        net = build_net(cfg, config["arch"])
        try:
            net.load_state_dict(
                {name[len(f"{k}.") :]: v for name, v in tensors.items() if name.startswith(f"{k}.")}
            )
        except RuntimeError as e:
            first = str(e).strip().splitlines()[1:2] or [str(e)]
            raise ValueError(
                f"{path}: member {k} does not fit predictor.json's arch ({first[0].strip()})"
            ) from None
        nets.append(net)
    return nets


def predict_spoa(folder: str | Path, states: GameStates) -> np.ndarray:
    """Predicted sPoA of each state, with the predictor saved in ``folder``."""
    return load_predictor(folder).predict(states)["spoa"]
