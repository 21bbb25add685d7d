"""``motion-image-progress``: the image motion model as a reward machine, paid for progress only.

Why. ``motion-image`` pays ``I / n`` for every pair of frames the model calls motion ``I``
(the paper's rule). Like the state reward it rewards *changes*, so an agent earns it again by
undoing and redoing a motion: on plate-slide-side the agents of ``results/image-100k`` spend
14–40% of their steps reaching, never slide, and fail, although there the model agrees with
the state labeller on the agents' own pairs (mean reward within 0.03 of the labeller's). The
state reward's cure, ``motion-progress`` (:mod:`clipmotion.rewards.progress`), tracks the
task's stage; this is its image counterpart, with the stage tracked from images:

* **stage** ``k`` = the highest label the *image model* gave a pair so far in the episode
  (0 at reset), ``k' = max(k, I(o, o'))`` (option ``advance="next"``: one stage at a time) with ``I`` as
  ``motion-image`` labels (arg-max class,
  ``min_confidence`` applied, so an unsure pair never advances the stage); the agent observes
  it as a one-hot of ``n + 1`` values appended to the state (:class:`ImageStageObservation`,
  which renders and scores every step, because the next action depends on it);
* **reward** ``r = w · (k' − k) + g · [k' = n and I(o, o') = n]``: each stage pays ``w`` once,
  when it is first reached, and only a pair the model calls *goal* pays per step.

What follows from it: the stage never falls within an episode, so a loop of states pays
nothing (repeating reach earns reach once); the stage terms of an episode sum to ``w · k_T``,
at most ``w · n``; the only per-step pay is the model's goal call. What it cannot do: a goal
false positive still pays every step it is repeated, and by itself there is no dense
within-stage term (``motion-progress``'s ``ψ`` needs distances, which a camera reward does not
have), so the reward is as sparse as the motion sequence is long; option ``potential=CKPT`` adds
one read from the frame (:mod:`clipmotion.vision.potential`, trained on frames with known states).
The stage comes from the image model at
training *and* evaluation time (the evaluator renders and scores too); the state labeller is
not used at evaluation. On-policy refresh (:mod:`clipmotion.vision.refresh`) measures the model on the
agent's transitions (``refresh_every=K``, accuracy and per-label reward gap against the state
labeller) and, with ``refresh_steps > 0``, fine-tunes it on them, as for ``motion-image``: the
trainer then hands the fine-tuned weights to its evaluator before every evaluation, and
``evaluate``, ``label --policy`` and ``collect agent:RUN_DIR`` load them from the checkpoint, so
the stage an agent observes always comes from the model its sampler scored with (one sampler
worker only: each worker would fine-tune a model of its own). ``refresh_confidence`` is refused:
a threshold chosen anew in the sampler would not reach the evaluator.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import torch

from clipmotion.envs.wrappers import with_stage_space
from clipmotion.rewards import StageTracker, Transitions, register_reward
from clipmotion.tasks import TaskSpec
from clipmotion.vision.checkpoint import ModelCard
from clipmotion.vision.potential import ImagePotential, card_targets, load_potential
from clipmotion.vision.potential_refresh import PREFIX, PotentialRefresher, potential_refresh_config
from clipmotion.vision.reward import MotionImageReward, _torch_threads

PSI_KEY = "potential."
"""Prefix of ψ̂'s weights in :meth:`ImageProgressReward.model_state` (the evaluator's copy takes both)."""

ADVANCES = ("any", "next")
"""How ``motion-image-progress``'s stage follows the labels (its ``advance`` option)."""


def advance_stage(
    stage: int, label: int, advance: str = "any", psi_next: np.ndarray | None = None, gate: list[float] | None = None
) -> int:
    """The stage after a pair labelled ``label`` at ``stage``: the running maximum (``any``), or
    ``stage + 1`` only for ``label == stage + 1`` (``next``); with ``gate`` (``next`` only), and only
    where ψ̂ of the pair's second frame at the stage it leaves, ``psi_next[stage]``, is ``≥ gate[stage]``."""
    if advance == "next":
        if label != stage + 1:
            return stage
        if gate is not None:
            if psi_next is None:
                raise ValueError("a gated stage needs psi_next, the potential of the pair's second frame")
            return stage + 1 if psi_next[stage] >= gate[stage] else stage
        return stage + 1
    return max(stage, label)


def confirm_stage(stage: int, proposed: int, streak: int, confirm: int = 1) -> tuple[int, int]:
    """The stage and the streak after a pair on which the stage rule proposes ``proposed``: with
    ``confirm`` m, a move is taken only on the m-th pair in a row that proposes one (``streak`` counts
    them; a pair that proposes none resets it, a move taken restarts it). ``confirm=1``: every move."""
    if proposed <= stage:
        return stage, 0
    if streak + 1 >= confirm:
        return proposed, 0
    return stage, streak + 1


class ImageProgressReward(MotionImageReward):
    """Stage progress from the image motion model's labels; only the model's goal calls pay per step.

    Options: ``model`` (a motion checkpoint), ``min_confidence`` (as ``motion-image``),
    ``stage_value`` w (1), ``goal_reward`` g (1), ``advance`` (``"any"``, default, or ``"next"``),
    ``potential`` (an image-potential checkpoint,
    :mod:`clipmotion.vision.potential`; none by default), and the scoring options of
    ``motion-image`` (``device``, ``batch_size``, ``threads``, ``precision``).

    With ``potential``, the stage term becomes a potential of (frame, stage),
    ``Φ(o, k) = w · (k + ψ̂_k(o))``, and ``r = Φ(o', k') − Φ(o, k) + g · [k' = n and I = n]``:
    the within-stage term of ``motion-progress`` read from the frame ``o`` alone.

    ``gate=[τ_0, …, τ_{n−1}]`` (with ``potential`` and ``advance="next"``): the stage moves from ``k`` to
    ``k + 1`` only where ψ̂_k(o') ≥ τ_k as well, and the goal pays only where ψ̂_n(o') ≥ τ_{n−1}. The
    thresholds are where real motions begin (:func:`~clipmotion.vision.potential.gate_thresholds`, which
    ``train-potential`` writes into the potential's metrics as ``gate``): a call of *hook* with the gripper
    nowhere near the handle, or of *goal* with the drawer shut, moves nothing and pays nothing. Why: on
    drawer-open (``results/image-potential-next``) the stage ran ahead of the state labeller's on 60–95%
    of the agents' steps and they farmed the goal calls that followed.

    ``advance="next"``: the stage moves only to the *next* one, ``k' = k + 1`` when the model calls
    the pair motion ``k + 1``, else ``k' = k``; a label further ahead is not enough. Why: with the
    running maximum (``"any"``) one false *slide* or *goal* call early in an episode moves the stage
    forward for good — the agents of ``results/image-potential-40k`` observed a stage ahead of the
    state labeller's on ~90% of their steps and farmed the goal calls that pay at the goal stage.

    ``potential_refresh_steps=S`` (with ``potential`` and ``refresh_every``; also ``potential_refresh_lr``,
    ``_batch_size``, ``_capacity``, ``_seed``, ``_log``): ψ̂ refreshed on the agent's own frames at each refresh,
    as the motion model is with ``refresh_steps`` (:mod:`clipmotion.vision.potential_refresh`); the evaluator,
    ``evaluate`` and ``collect agent:RUN_DIR`` take the tuned ψ̂ with the tuned motion model. Why: ψ̂ is trained
    on the recipe's episodes, and on push-back its level on the exploited agents' own frames scored R² −1.8 to −4.6.

    ``confirm=m`` (1): the stage moves only on the m-th pair in a row on which the rule above would move
    it (:func:`confirm_stage`); one stray call moves nothing. The count lives in the stage observation
    (reset with the episode), not in the observation the agent sees; the reward is still read from the
    observed stages. Why: on push-back no gate quantile stopped the false advances of the gated agents
    (ψ̂ was above τ on all of them), while five calls in a row, replayed offline, held one agent's stage
    with the state stage and cost the held-out agents' stage nothing (``results/image-gate/offline-push-back.md``).
    """

    name = "motion-image-progress"

    def __init__(
        self,
        task: TaskSpec,
        model: str | Path | None = None,
        stage_value: float = 1.0,
        goal_reward: float = 1.0,
        potential: str | Path | None = None,
        advance: str = "any",
        gate: list[float] | None = None,
        confirm: int = 1,
        **kw: Any,
    ) -> None:
        psi_refresh = {k: kw.pop(k) for k in list(kw) if k.startswith(PREFIX)}
        if kw.get("refresh_confidence"):
            raise ValueError(
                f"{self.name} does not choose its threshold anew at each refresh (got refresh_confidence="
                f"{kw['refresh_confidence']!r}): its evaluator tracks the stage with the sampler's fine-tuned "
                "weights, not with a threshold chosen in the sampler; give min_confidence=P instead"
            )
        for key, value in (("stage_value", stage_value), ("goal_reward", goal_reward)):
            if not isinstance(value, int | float) or isinstance(value, bool) or not np.isfinite(value) or value < 0:
                raise ValueError(f"{self.name} option {key!r} must be a finite number >= 0, got {value!r}")
        if advance not in ADVANCES:
            raise ValueError(f"{self.name} option 'advance' must be one of {', '.join(ADVANCES)}, got {advance!r}")
        if not isinstance(confirm, int) or isinstance(confirm, bool) or confirm < 1:
            raise ValueError(
                f"{self.name} option 'confirm' must be a whole number >= 1 (the pairs in a row that move the "
                f"stage; 1: every one), got {confirm!r}"
            )
        psi_config = potential_refresh_config(psi_refresh, kw.get("refresh_every"))
        if psi_config is not None and potential is None:
            options = sorted(psi_refresh)
            raise ValueError(f"{self.name}: potential refresh options {options} fine-tune ψ̂: give potential=CKPT")
        if gate is not None:
            if potential is None or advance != "next":
                raise ValueError(
                    f"{self.name} option 'gate' reads the potential at the stage it leaves: it needs "
                    f"potential=CKPT and advance='next' (got potential={potential!r}, advance={advance!r})"
                )
            if (
                not isinstance(gate, list | tuple)
                or len(gate) != task.n
                or not all(isinstance(v, int | float) and not isinstance(v, bool) and 0 <= v <= 1 for v in gate)
            ):
                raise ValueError(
                    f"{self.name} option 'gate' must be a list of {task.n} thresholds in [0, 1], one per stage "
                    f"0..{task.n - 1} of {task.name} (the potential's metrics 'gate'), got {gate!r}"
                )
        super().__init__(task, model=model, **kw)
        self.gate = None if gate is None else [float(v) for v in gate]
        """ψ̂_k(o') must reach ``gate[k]`` for the stage to leave ``k`` (None: no gate)."""
        self.stage_value, self.goal_reward = float(stage_value), float(goal_reward)
        self.advance = advance
        """How a label moves the stage: ``any`` (to any higher label) or ``next`` (one stage at a time)."""
        self.confirm = confirm
        """Pairs in a row that must each move the stage before it moves (1: every one)."""
        self.tracker = StageTracker(task)
        """The one-hot layout of ``motion-progress``'s stage (its labels are the image model's here)."""
        self.dim = self.tracker.dim
        self._episode_text: torch.Tensor | None = None
        self._seen_frames: list[np.ndarray] = []
        """The frames :meth:`label_pair` scored since :meth:`start_episode`: ``o_0``, then each ``o'``."""
        self._seen_sims: list[np.ndarray] = []
        """Their pairs' similarities, in order (what :meth:`rewards` reuses for that episode's batch)."""
        self.potential: ImagePotential | None = None
        """The one-frame ψ̂ (``potential=CKPT``); None: stages only."""
        self.potential_path = None if potential is None else str(potential)
        if potential is not None:
            self.potential, card = load_potential(potential, task=task, device=self.classifier.device)
            self.potential_card: ModelCard = card
            if card.render != self.render_config:
                raise ValueError(
                    f"{self.name}: the potential {potential} was trained on {card.render.size} px frames of camera "
                    f"{card.render.camera!r}, the motion model on {self.render_config.size} px of "
                    f"{self.render_config.camera!r}: both must read the same frames"
                )
        self.potential_refresher: PotentialRefresher | None = None
        """On-policy refresh of ψ̂ (``potential_refresh_steps`` …, :mod:`clipmotion.vision.potential_refresh`)."""
        if psi_config is not None and self.potential is not None:
            pair_weight = float(self.potential_card.training.get("config", {}).get("pair_weight", 0.0))
            self.potential_refresher = PotentialRefresher(
                self.potential, task, psi_config, targets=card_targets(self.potential_card), pair_weight=pair_weight
            )

    @property
    def stage_dim(self) -> int:
        """Values appended to the observation: the one-hot of stages 0 .. n."""
        return self.dim

    def split(self, aug: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(…, D + n + 1) -> (…, D)`` raw states and ``(…,)`` int stages (:meth:`StageTracker.split`)."""
        return self.tracker.split(aug)

    def augment(self, obs: np.ndarray, stage: int) -> np.ndarray:
        """A raw state with the stage's one-hot appended (:meth:`StageTracker.augment`)."""
        return self.tracker.augment(obs, stage)

    def next_stage(self, stage: int, label: int, next_frame: np.ndarray | None = None) -> int:
        """The stage after a pair labelled ``label`` at ``stage`` (see ``advance``); with ``gate``, the
        pair's second frame ``next_frame`` is read by the potential."""
        psi_next = None
        if self.gate is not None and label == stage + 1:
            if next_frame is None:
                raise ValueError(f"{self.name} with option 'gate' needs the pair's second frame to move the stage")
            psi_next = self._psi_values(np.asarray(next_frame)[None])[0]
        return advance_stage(stage, label, self.advance, psi_next, self.gate)

    def confirmed_stage(
        self, stage: int, label: int, streak: int, next_frame: np.ndarray | None = None
    ) -> tuple[int, int]:
        """:meth:`next_stage` taken only on the ``confirm``-th pair in a row that moves it: the stage and
        the streak after the pair (:func:`confirm_stage`)."""
        return confirm_stage(stage, self.next_stage(stage, label, next_frame), streak, self.confirm)

    def start_episode(self) -> None:
        """Encode the class texts for the pairs :meth:`label_pair` scores until the next call (the
        weights do not change within an episode)."""
        with _torch_threads(self.threads):
            self._episode_text = self.classifier.text_features(self.precision)
        self._seen_frames, self._seen_sims = [], []

    def label_pair(self, frame: np.ndarray, next_frame: np.ndarray) -> int:
        """The model's label of one pair of frames ``(o, o')``, as :meth:`labels` gives it (with the
        texts that :meth:`start_episode` encoded, if it was called)."""
        with _torch_threads(self.threads):
            sims = self.classifier.similarities(
                np.asarray(frame)[None], np.asarray(next_frame)[None], batch_size=1, precision=self.precision,
                text=self._episode_text,
            )  # fmt: skip
        if not self._seen_frames:
            self._seen_frames.append(np.asarray(frame))
        self._seen_frames.append(np.asarray(next_frame))
        self._seen_sims.append(sims[0])
        return int(self._labels(sims)[0])

    def _episode_similarities(self, batch: Transitions) -> np.ndarray:
        """The batch's similarities: those :meth:`label_pair` computed as the episode ran, when the
        batch is exactly that episode's pairs (the sampler's batch, right after the episode), else
        scored now. The stage tracker has already scored every pair of an episode it observed, so
        the goal calls need no second pass of the model over them."""
        frames, next_frames = self._frames(batch, "frames", "next_frames")
        seen = self._seen_frames
        if (
            len(self._seen_sims) == len(frames) > 0
            and np.array_equal(frames[1:], next_frames[:-1])
            and np.array_equal(frames[0], seen[0])
            and np.array_equal(next_frames, np.stack(seen[1:]))
        ):
            return np.stack(self._seen_sims)
        return self.similarities(batch)

    def rewards(self, batch: Transitions) -> np.ndarray:
        """``w · (k' − k) + g · [k' = n and I = n]``; the stages are read from the augmented states."""
        _, stage = self.split(batch.obs)
        _, next_stage = self.split(batch.next_obs)
        if np.any(next_stage < stage):
            raise ValueError(f"{self.name}: a stage fell within a transition; the observations are not one episode's")
        sims = self._episode_similarities(batch)
        labels = self._labels(sims)
        self._observed(batch, sims)  # the refresher: measured on the agent's transitions, maybe fine-tuned after
        goal = (labels == self.task.n) & (next_stage == self.task.n)
        progress = next_stage - stage
        if self.potential is not None:
            frames, next_frames = self._frames(batch, "frames", "next_frames")
            values, next_values = self.psi_pair_values(frames, next_frames)
            rows = np.arange(len(frames))
            before, after = values[rows, stage.astype(np.int64)], next_values[rows, next_stage.astype(np.int64)]
            progress = progress + after - before
            if self.gate is not None:  # at the goal stage, `after` is ψ̂_n(o')
                goal &= after >= self.gate[-1]
            if self.potential_refresher is not None:  # after ψ̂ paid this batch: a refresh tunes it for the next
                raw, next_raw = self.split(batch.obs)[0], self.split(batch.next_obs)[0]
                with _torch_threads(self.threads):  # ψ̂'s values as it paid them: the refresh measures those
                    self.potential_refresher.observe(
                        raw, next_raw, frames, next_frames, stage, next_stage, psi_hat=(values, next_values)
                    )
        return (self.stage_value * progress + self.goal_reward * goal).astype(np.float32)

    @property
    def fine_tunes(self) -> bool:
        """Whether on-policy refresh changes the motion model's weights or ψ̂'s."""
        psi = self.potential_refresher is not None and self.potential_refresher.config.steps > 0
        return psi or super().fine_tunes

    def model_state(self) -> dict[str, torch.Tensor]:
        """The motion model's weights and, with ψ̂ refresh, ψ̂'s under ``potential.``."""
        state = super().model_state()
        if self.potential_refresher is not None and self.potential is not None:
            state |= {f"{PSI_KEY}{k}": v for k, v in self.potential.state_dict().items()}
        return state

    def load_model_state(self, state: dict[str, torch.Tensor]) -> None:
        psi = {k.removeprefix(PSI_KEY): v for k, v in state.items() if k.startswith(PSI_KEY)}
        super().load_model_state({k: v for k, v in state.items() if not k.startswith(PSI_KEY)})
        if psi:
            if self.potential is None:
                raise ValueError(f"{self.name}: the weights hold a fine-tuned potential, this reward has none")
            self.potential.load_state_dict(psi)

    def refresh_state(self) -> dict[str, Any] | None:
        """The motion model's refresh state and, under ``"potential"``, ψ̂'s."""
        state = super().refresh_state()
        if state is not None and self.potential_refresher is not None:
            state["potential"] = self.potential_refresher.state_dict()
        return state

    def load_refresh_state(self, state: dict[str, Any]) -> None:
        mine, theirs = self.potential_refresher is not None, state.get("potential") is not None
        if mine != theirs:
            has = ("a", "no") if mine else ("no", "a")
            raise ValueError(f"{self.name} has {has[0]} potential refresh, the checkpointed refresh state {has[1]}")
        super().load_refresh_state(state)
        if self.potential_refresher is not None:
            self.potential_refresher.load_state_dict(state["potential"])

    def load_refreshed_weights(self, state: dict[str, Any]) -> None:
        """The motion model's fine-tuned weights (if it was tuned) and ψ̂'s (with ψ̂ refresh)."""
        psi = (state.get("potential") or {}).get("model")
        if isinstance(state.get("model"), dict):
            super().load_refreshed_weights(state)
        elif psi is None:
            raise ValueError("holds no fine-tuned model weights (a refresh state with 'model')")
        if psi is not None:
            if self.potential is None:
                raise ValueError(f"holds a fine-tuned potential, and this {self.name} reward has none")
            self.potential.load_state_dict(psi)

    def psi_pair_values(self, frames: np.ndarray, next_frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(B, n + 1)`` ψ̂ at every stage of each pair's two frames; consecutive pairs of one episode
        (each ``o`` the ``o'`` before it) score every frame once."""
        if len(frames) > 1 and np.array_equal(frames[1:], next_frames[:-1]):
            values = self._psi_values(np.concatenate([frames, next_frames[-1:]]))
            return values[:-1], values[1:]
        return self._psi_values(frames), self._psi_values(next_frames)

    def _psi_values(self, frames: np.ndarray) -> np.ndarray:
        """``(B, n + 1)`` the potential model's outputs (every stage) for each frame."""
        if self.potential is None:
            raise ValueError(f"{self.name}: no potential model (option potential=CKPT)")
        with _torch_threads(self.threads):
            return self.potential.predict(np.asarray(frames), batch_size=self.batch_size).astype(np.float64)

    def describe(self) -> str:
        text = super().describe()
        if self.potential is None:
            return text
        card = self.potential_card
        gate = "" if self.gate is None else f"; stage gate ψ̂ ≥ {self.gate}"
        confirm = "" if self.confirm == 1 else f"; a stage moves after {self.confirm} calls in a row"
        potential = f"potential {self.potential_path} ({card.model.arch}, {card.pretrained.describe()})"
        return f"{text}; {potential}{gate}{confirm}"

    def _observed(self, batch: Transitions, sims: np.ndarray) -> np.ndarray:
        """The refresher labels the raw states under the stage one-hots."""
        raw = batch._replace(obs=self.split(batch.obs)[0], next_obs=self.split(batch.next_obs)[0])
        return super()._observed(raw, sims)

    def observe(self, env: gym.Env) -> ImageStageObservation:
        """``env`` with the stage this model tracks appended to its observations."""
        return ImageStageObservation(env, self)


class ImageStageObservation(gym.Wrapper):
    """Append the one-hot of the stage that an image motion model tracks: ``k' = max(k, I(o, o'))``
    (with the reward's ``advance="next"``, ``k + 1`` only when ``I = k + 1``; with its ``gate``, and
    ψ̂_k(o') ≥ τ_k, which renders nothing more: the potential reads the frame just rendered; with its
    ``confirm`` m, only on the m-th such pair in a row, counted here and reset with the episode).

    The env must render the frames the model was trained on (``make_env(task, render=
    reward.render_config)``). Every step renders the new frame and scores the pair; ``render()``
    returns the frame of the current state without rendering it again, so an episode loop that
    also keeps the frames (:func:`~clipmotion.envs.episode.run_episode`) renders each once.
    ``info["stage"]`` is the stage, ``info["image_motion"]`` the model's label of the step.
    """

    def __init__(self, env: gym.Env, reward: ImageProgressReward) -> None:
        super().__init__(env)
        self.reward_model = reward
        self.observation_space = with_stage_space(env.observation_space, reward.stage_dim)
        self._frame: np.ndarray | None = None
        self._stage = 0
        self._streak = 0
        """Pairs in a row so far that would have moved the stage (the reward's ``confirm``)."""

    @property
    def stage(self) -> int:
        if self._frame is None:
            raise RuntimeError("call reset() before reading the stage")
        return self._stage

    def _frame_now(self) -> np.ndarray:
        frame = self.env.render()
        if frame is None:
            r = self.reward_model.render_config
            raise ValueError(
                f"{self.reward_model.name} needs the env to render {r.size} px frames of camera {r.camera!r}: "
                f"make_env(task, render={{'size': {r.size}, 'camera': '{r.camera}'}})"
            )
        return np.asarray(frame)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.reward_model.start_episode()
        self._frame, self._stage, self._streak = self._frame_now(), 0, 0
        aug = self.reward_model.augment(obs, 0).astype(self.observation_space.dtype)
        return aug, {**info, "stage": 0}

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._frame is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        frame = self._frame_now()
        label = self.reward_model.label_pair(self._frame, frame)
        self._stage, self._streak = self.reward_model.confirmed_stage(self._stage, label, self._streak, frame)
        self._frame = frame
        aug = self.reward_model.augment(obs, self._stage).astype(self.observation_space.dtype)
        return aug, reward, terminated, truncated, {**info, "stage": self._stage, "image_motion": label}

    def render(self) -> Any:
        """The current state's frame (rendered by the last reset or step)."""
        return self._frame if self._frame is not None else self.env.render()


register_reward(ImageProgressReward.name, ImageProgressReward)
