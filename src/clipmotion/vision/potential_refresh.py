"""On-policy refresh of the image potential ψ̂: fine-tuned on the agent's own frames.

Why. ``motion-image-progress`` with ``potential=CKPT`` pays the within-stage term
``ψ̂_k(o') − ψ̂_k(o)``, and ψ̂ was trained on the recipe's episodes (scripted expert, recipe
agents, uniform actions), not on the states a new agent drives the arm into. On push-back
the ψ̂ level on exploited agents' own frames scored R² −1.8 to −4.6
(``results/image-gate/psi-on-agents-push-back.md``), and with the state labeller's perfect
stages but no within-stage term the state reward learnt nothing by 100K samples
(``results/stage-only-200k``): the within-stage term is what teaches that task, and it is
read on the agent's states. The motion model's refresher (:mod:`clipmotion.vision.refresh`)
already relabels the agent's transitions from states while it trains in simulation; this
does the same for ψ̂.

What. Every ``every`` scored samples, the pairs of frames the reward scored since the last
refresh join a bounded pool with their targets — ``motion-progress``'s ``ψ_k`` of both
states at every stage (:func:`~clipmotion.vision.potential.potential_targets`, with the
potential's own target options) — and ψ̂ takes ``steps`` AdamW steps on uniform batches of
pairs from the pool, with the loss it was trained with
(:func:`~clipmotion.vision.potential.potential_loss`, its card's ``pair_weight`` step term).
Before fine-tuning, each refresh measures ψ̂ on the new window (held out from what it was
tuned on): the frames' error at every stage and, on the pairs that stay in their stage (the
image stage the agent observed), the within-stage reward ``Δψ̂_k`` against the states' ``Δψ_k``
(mean absolute difference and correlation). ``steps=0`` only measures.

States are read only here, in simulation, to make targets; a deployed reward sees frames.
:meth:`PotentialRefresher.state_dict` is what a resumed run needs to go on as the uninterrupted
run would (the trainer keeps it in each checkpoint's ``reward-<worker>.pt``, beside the motion
model's refresh state).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from clipmotion.tasks import TaskSpec
from clipmotion.vision.potential import ImagePotential, correlation, potential_loss, potential_targets
from clipmotion.vision.refresh import append_row, check_refresh_counts, write_log

POTENTIAL_REFRESH_FIELDS = (
    "refresh", "samples", "pairs", "psi_mae", "psi_r2", "within_pairs", "within_mae", "within_corr",
    "pool", "steps", "loss",
)  # fmt: skip
"""Columns of the potential's refresh log, one row per refresh."""


@dataclass(frozen=True)
class PotentialRefreshConfig:
    every: int
    """Refresh after this many scored samples (the reward's ``refresh_every``)."""
    steps: int = 50
    """Fine-tuning steps per refresh; 0 = only measure ψ̂ on the agent's frames."""
    batch_size: int = 32
    """Pairs per step (``2 × batch_size`` frames: each pair's two)."""
    capacity: int = 10_000
    """Pairs kept in the pool (the newest; older ones drop out)."""
    lr: float = 1e-4
    """AdamW learning rate of the refresh steps."""
    seed: int = 0
    """Seeds the batches drawn from the pool."""
    log: str | None = None
    """CSV file the rows are appended to (created with a header)."""

    def __post_init__(self) -> None:
        check_refresh_counts(self, PREFIX)


PREFIX = "potential_refresh_"
"""Reward options of this refresher: ``potential_refresh_steps`` …"""


def potential_refresh_config(options: dict[str, Any], every: int | None) -> PotentialRefreshConfig | None:
    """A :class:`PotentialRefreshConfig` from reward options ``potential_refresh_*`` (``None`` when there
    are none), refreshed every ``every`` samples (the reward's ``refresh_every``); an unknown option, or
    one without ``refresh_every``, is an error."""
    mine = {k.removeprefix(PREFIX): v for k, v in options.items() if k.startswith(PREFIX)}
    if not mine:
        return None
    known = sorted(k for k in asdict(PotentialRefreshConfig(every=1)) if k != "every")
    allowed = ", ".join(PREFIX + k for k in known)
    unknown = sorted(PREFIX + k for k in set(mine) - set(known))
    if unknown:
        raise ValueError(f"unknown image reward option(s) {unknown}; potential refresh options: {allowed}")
    if every is None:
        raise ValueError(
            f"potential refresh options ({', '.join(sorted(PREFIX + k for k in mine))}) refresh at the motion "
            "model's cadence: give refresh_every=K as well (refresh_steps=0 leaves the motion model as it is)"
        )
    return PotentialRefreshConfig(every=every, **mine)


class PotentialRefresher:
    """The pool of the agent's pairs of frames with their states' ψ, and the refresh steps of one ψ̂."""

    def __init__(
        self, potential: ImagePotential, task: TaskSpec, config: PotentialRefreshConfig,
        targets: dict[str, Any] | None = None, pair_weight: float = 0.0,
    ) -> None:  # fmt: skip
        self.potential, self.task, self.config = potential, task, config
        self.targets = dict(targets or {})
        """``motion-progress`` options of the targets (the potential card's)."""
        self.pair_weight = float(pair_weight)
        """λ of the step term (the potential card's ``pair_weight``; 0: frames only)."""
        self.history: list[dict[str, Any]] = []
        self._frames: list[np.ndarray] = []  # per pool entry: (2, H, W, 3) (o, o')
        self._psi: list[np.ndarray] = []  # per pool entry: (2, n + 1) ψ of s and s'
        self._pending: list[dict[str, np.ndarray]] = []  # the window since the last refresh, per batch
        self._since = 0
        self._samples = 0
        self._gen = torch.Generator().manual_seed(config.seed)
        self._opt: torch.optim.Optimizer | None = None

    def observe(
        self, obs: np.ndarray, next_obs: np.ndarray, frames: np.ndarray, next_frames: np.ndarray,
        stage: np.ndarray, next_stage: np.ndarray, psi_hat: tuple[np.ndarray, np.ndarray],
    ) -> dict[str, Any] | None:  # fmt: skip
        """Record scored pairs: raw states, their frames and the image stages the agent observed; refresh
        (and return its row) when ``every`` samples have been scored since the last refresh. ``psi_hat``:
        ψ̂'s ``(B, n + 1)`` values of both frames as the reward scored them (ψ̂ changes only at a refresh,
        so they are what the refresh measures)."""
        n = len(obs)
        psi = potential_targets(self.task, np.concatenate([obs, next_obs]), self.targets)
        psi = np.stack([psi[:n], psi[n:]], axis=1)
        pairs = np.stack([np.asarray(frames), np.asarray(next_frames)], axis=1)
        pred = np.stack([np.asarray(v, dtype=np.float64) for v in psi_hat], axis=1)
        self._pending.append(
            {"frames": pairs, "psi": psi, "pred": pred, "stage": np.asarray(stage), "next": np.asarray(next_stage)}
        )
        self._since += len(psi)
        self._samples += len(psi)
        if self._since >= self.config.every:
            return self.refresh()
        return None

    def refresh(self) -> dict[str, Any]:
        """Measure ψ̂ on the window since the last refresh, add it to the pool, then fine-tune."""
        window = {k: np.concatenate([p[k] for p in self._pending]) for k in self._pending[0]}
        row = {"refresh": len(self.history) + 1, "samples": self._samples, **self._measure(window)}
        if self.config.steps:
            self._frames.extend(window["frames"])
            self._psi.extend(window["psi"])
            extra = len(self._psi) - self.config.capacity
            if extra > 0:
                del self._frames[:extra], self._psi[:extra]
        loss = self._fine_tune() if self.config.steps else float("nan")
        row |= {"pool": len(self._psi), "steps": self.config.steps, "loss": loss}
        self.history.append(row)
        self._pending, self._since = [], 0
        if self.config.log:
            append_row(self.config.log, row, POTENTIAL_REFRESH_FIELDS)
        return row

    def _measure(self, window: dict[str, np.ndarray]) -> dict[str, Any]:
        """ψ̂ against ψ on the window: every frame at every stage, and the within-stage step."""
        psi, pred = window["psi"], window["pred"]
        ss_tot = float(((psi - psi.reshape(-1, psi.shape[-1]).mean(0)) ** 2).sum())
        within = window["stage"] == window["next"]
        rows, k = np.flatnonzero(within), window["stage"][within].astype(np.int64)
        step, step_hat = psi[rows, 1, k] - psi[rows, 0, k], pred[rows, 1, k] - pred[rows, 0, k]
        return {
            "pairs": len(psi),
            "psi_mae": float(np.abs(pred - psi).mean()),
            "psi_r2": 1.0 - float(((pred - psi) ** 2).sum()) / ss_tot if ss_tot > 0 else None,
            "within_pairs": len(rows),
            "within_mae": float(np.abs(step_hat - step).mean()) if len(rows) else None,
            "within_corr": correlation(step, step_hat),
        }

    def _fine_tune(self) -> float:
        model = self.potential
        opt = self._optimizer()
        psi = torch.from_numpy(np.stack(self._psi))  # (N, 2, n + 1)
        scale = None
        if self.pair_weight > 0:
            scale = ((psi[:, 1] - psi[:, 0]) ** 2).mean(0).clamp_min(1e-8)
        losses = []
        model.train()
        try:
            for _ in range(self.config.steps):
                idx = torch.randint(len(self._psi), (self.config.batch_size,), generator=self._gen).numpy()
                pairs = np.stack([self._frames[i] for i in idx])  # (P, 2, H, W, 3)
                x = model.pixels(np.concatenate([pairs[:, 0], pairs[:, 1]]))  # every o first, then their o'
                target = torch.cat([psi[idx, 0], psi[idx, 1]]).to(model.device)
                loss = potential_loss(model(x), target, self.pair_weight, scale)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                losses.append(loss.item())
        finally:
            model.eval()
        return float(np.mean(losses))

    def _optimizer(self) -> torch.optim.Optimizer:
        if self._opt is None:
            self._opt = torch.optim.AdamW(self.potential.parameters(), lr=self.config.lr)
        return self._opt

    def state_dict(self) -> dict[str, Any]:
        """Tensors and plain values (``torch.load(weights_only=True)`` reads them back); a measure-only
        refresher (``steps=0``) never changes ψ̂, so it keeps neither weights nor frames."""
        tuned = self.config.steps > 0
        return {
            "config": asdict(self.config) | {"log": None},
            "model": {k: v.detach().cpu() for k, v in self.potential.state_dict().items()} if tuned else None,
            "optimizer": None if self._opt is None else self._opt.state_dict(),
            "generator": self._gen.get_state(),
            "frames": torch.from_numpy(np.stack(self._frames)) if self._frames else None,
            "psi": torch.from_numpy(np.stack(self._psi)) if self._psi else None,
            "pending": [{k: torch.from_numpy(v) for k, v in p.items()} for p in self._pending],
            "since": self._since,
            "samples": self._samples,
            "history": [dict(row) for row in self.history],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`; a state from a refresher of other settings is a ``ValueError``."""
        mine = asdict(self.config) | {"log": None}
        if state.get("config") != mine:
            theirs = state.get("config")
            raise ValueError(f"the checkpointed potential refresh state has settings {theirs}, this reward {mine}")
        if state["model"] is not None:
            self.potential.load_state_dict(state["model"])
        if state["optimizer"] is not None:
            self._optimizer().load_state_dict(state["optimizer"])
        self._gen.set_state(state["generator"])
        self._frames = [] if state["frames"] is None else list(state["frames"].numpy())
        self._psi = [] if state["psi"] is None else list(state["psi"].numpy())
        self._pending = [{k: v.numpy() for k, v in p.items()} for p in state["pending"]]
        self._since, self._samples = int(state["since"]), int(state["samples"])
        self.history = [dict(row) for row in state["history"]]


def write_potential_log(path: str | Path, rows: list[dict[str, Any]]) -> None:
    """``path`` anew with a header and ``rows`` (a resumed run's history), atomically."""
    write_log(path, rows, POTENTIAL_REFRESH_FIELDS)
