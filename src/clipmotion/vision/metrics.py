"""Classification metrics of an image model against the state labels, and the confusion plot."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def confusion_matrix(y: np.ndarray, pred: np.ndarray, classes: int) -> np.ndarray:
    """``(K, K)`` int64 counts; row = true class, column = predicted class."""
    y, pred = np.asarray(y, dtype=np.int64), np.asarray(pred, dtype=np.int64)
    if y.shape != pred.shape:
        raise ValueError(f"labels {y.shape} and predictions {pred.shape} differ in shape")
    return np.bincount(y * classes + pred, minlength=classes * classes).reshape(classes, classes)


def scores(y: np.ndarray, pred: np.ndarray, names: Sequence[str]) -> dict[str, Any]:
    """Accuracy, macro-F1 and per-class precision / recall / F1 / support.

    Macro-F1 averages the F1 of the classes that occur in ``y`` or in ``pred`` (as
    scikit-learn does by default); a class never seen nor predicted does not count.
    """
    k = len(names)
    cm = confusion_matrix(y, pred, k)
    tp = np.diag(cm).astype(np.float64)
    support, predicted = cm.sum(1), cm.sum(0)
    precision = np.divide(tp, predicted, out=np.zeros(k), where=predicted > 0)
    recall = np.divide(tp, support, out=np.zeros(k), where=support > 0)
    denom = precision + recall
    f1 = np.divide(2 * precision * recall, denom, out=np.zeros(k), where=denom > 0)
    present = (support > 0) | (predicted > 0)
    n = int(cm.sum())
    return {
        "n": n,
        "accuracy": float(tp.sum() / n) if n else float("nan"),
        "macro_f1": float(f1[present].mean()) if present.any() else float("nan"),
        "majority_rate": float(support.max() / n) if n else float("nan"),
        "per_class": {
            name: {
                "precision": float(precision[i]),
                "recall": float(recall[i]),
                "f1": float(f1[i]),
                "support": int(support[i]),
            }
            for i, name in enumerate(names)
        },
        "confusion": cm.tolist(),
    }


def report(y: np.ndarray, pred: np.ndarray, names: Sequence[str], policies: np.ndarray) -> dict[str, Any]:
    """:func:`scores` overall and per collecting policy."""
    out = scores(y, pred, names)
    out["per_policy"] = {
        str(p): {k: v for k, v in scores(y[policies == p], pred[policies == p], names).items() if k != "per_class"}
        for p in sorted(set(np.asarray(policies).tolist()))
    }
    return out


CONFIDENCE_GRID = tuple(round(0.05 * i, 2) for i in range(20))
"""Thresholds :func:`choose_min_confidence` tries: 0 (the paper's arg-max), 0.05 … 0.95."""


def motion_labels(similarities: np.ndarray, tau: float, min_confidence: float = 0.0) -> np.ndarray:
    """``(B,)`` int64 labels of a motion model: the arg-max class of each pair (the paper's
    rule), except that a pair whose class probability ``softmax(τ·cos)`` is below
    ``min_confidence`` is labelled unwanted (0): an unsure model pays nothing.

    Why: an agent trained on an image reward drives it to the pairs where the model is
    wrong, and many of those are unsure calls. On drawer-open's held-out agent episodes
    (``results/vision-agents``), 0.8 — the threshold chosen on the model's validation
    split — halves the unwanted pairs the motion model calls a motion (626 → 317 of 4,000)
    and keeps 792 of its 887 right motion calls. ``min_confidence = 0`` is the arg-max
    itself; below ``1 / (n + 1)`` no pair is ever unsure.
    """
    sims = np.asarray(similarities, dtype=np.float64)
    labels = sims.argmax(1).astype(np.int64)
    if min_confidence > 0:
        z = tau * sims
        z = z - z.max(1, keepdims=True)
        top = 1.0 / np.exp(z).sum(1)  # softmax at the arg-max, where z = 0
        labels[top < min_confidence] = 0
    return labels


def predicted_labels(kind: str, similarities: np.ndarray, tau: float, min_confidence: float = 0.0) -> np.ndarray:
    """``(B,)`` int64 labels of an image model: :func:`motion_labels` for a ``motion`` model (with
    ``min_confidence``), the arg-max (0 not-goal, 1 goal) for ``zsrm``."""
    if kind == "motion":
        return motion_labels(similarities, tau, min_confidence)
    return np.asarray(similarities).argmax(1).astype(np.int64)


def similarity_rewards(
    kind: str, similarities: np.ndarray, n: int, tau: float, min_confidence: float = 0.0
) -> np.ndarray:
    """``(B,)`` float32 rewards from a model's similarities: ``motion``, the class ``/ n`` of
    :func:`motion_labels` (``motion-image``); ``zsrm``, the goal probability
    ``sigmoid(τ·(cos_goal − cos_not))`` (``min_confidence`` is the motion model's only)."""
    sims = np.asarray(similarities)
    if kind == "motion":
        return (motion_labels(sims, tau, min_confidence) / n).astype(np.float32)
    return (1.0 / (1.0 + np.exp(-tau * (sims[:, 1] - sims[:, 0])))).astype(np.float32)


def reward_agreement(
    kind: str, similarities: np.ndarray, targets: np.ndarray, n: int, tau: float, min_confidence: float = 0.0
) -> dict[str, float]:
    """Mean per-step reward of an image model against the state labeller's on the same transitions.

    ``motion``: the model's label ``/ n`` (:func:`motion_labels`, with ``min_confidence``)
    against the state label's ``label / n`` (the ``motion-image`` and ``motion-state``
    rewards); ``zsrm``: the goal probability ``sigmoid(τ·(cos_goal − cos_not))`` (the
    ``zsrm`` reward) against the state's goal indicator. ``gap`` = model − state: an agent
    that finds the model's mistakes earns it.
    """
    y = np.asarray(targets)
    model = similarity_rewards(kind, similarities, n, tau, min_confidence).astype(np.float64)
    state = y / n if kind == "motion" else (y == 1).astype(np.float64)
    m, s = (float(model.mean()), float(state.mean())) if len(y) else (float("nan"), float("nan"))
    return {"model": m, "state": s, "gap": m - s}


def choose_min_confidence(
    similarities: np.ndarray, targets: np.ndarray, n: int, tau: float, grid: Sequence[float] = CONFIDENCE_GRID
) -> float:
    """The threshold of ``grid`` whose motion reward is closest to the state labeller's on
    these pairs (smallest ``|gap|``; the lowest threshold of a tie). Choose it on pairs the
    model was not trained on, and check it on others (``eval-model --min-confidence val``)."""
    if len(targets) == 0:
        raise ValueError("choose_min_confidence needs at least one labelled pair")
    gaps = [abs(reward_agreement("motion", similarities, targets, n, tau, t)["gap"]) for t in grid]
    return float(grid[int(np.argmin(gaps))])


def plot_confusion(cm: np.ndarray, names: Sequence[str], path: str | Path, title: str) -> None:
    """Row-normalised confusion matrix with the counts, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cm = np.asarray(cm)
    rows = cm.sum(1, keepdims=True)
    frac = np.divide(cm, rows, out=np.zeros(cm.shape, dtype=float), where=rows > 0)
    k = len(names)
    fig, ax = plt.subplots(figsize=(1.1 * k + 2.5, 1.0 * k + 2))
    im = ax.imshow(frac, cmap="Blues", vmin=0, vmax=1)
    for i in range(k):
        for j in range(k):
            ax.text(
                j,
                i,
                f"{frac[i, j]:.2f}\n({cm[i, j]})",
                ha="center",
                va="center",
                fontsize=8,
                color="white" if frac[i, j] > 0.5 else "black",
            )
    ax.set_xticks(range(k), names, rotation=30, ha="right")
    ax.set_yticks(range(k), names)
    ax.set_xlabel("predicted (image model)")
    ax.set_ylabel("true (state labeller)")
    ax.set_title(title, fontsize=10)
    fig.colorbar(im, ax=ax, fraction=0.046, label="fraction of the true class")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
