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


def similarity_rewards(kind: str, similarities: np.ndarray, n: int, tau: float) -> np.ndarray:
    """``(B,)`` float32 rewards from a model's similarities: ``motion``, the arg-max class ``/ n``
    (``motion-image``); ``zsrm``, the goal probability ``sigmoid(τ·(cos_goal − cos_not))``."""
    sims = np.asarray(similarities)
    if kind == "motion":
        return (sims.argmax(1) / n).astype(np.float32)
    return (1.0 / (1.0 + np.exp(-tau * (sims[:, 1] - sims[:, 0])))).astype(np.float32)


def reward_agreement(kind: str, similarities: np.ndarray, targets: np.ndarray, n: int, tau: float) -> dict[str, float]:
    """Mean per-step reward of an image model against the state labeller's on the same transitions.

    ``motion``: the model's ``argmax / n`` against the state label's ``label / n`` (the
    ``motion-image`` and ``motion-state`` rewards); ``zsrm``: the goal probability
    ``sigmoid(τ·(cos_goal − cos_not))`` (the ``zsrm`` reward) against the state's goal
    indicator. ``gap`` = model − state: an agent that finds the model's mistakes earns it.
    """
    y = np.asarray(targets)
    model = similarity_rewards(kind, similarities, n, tau).astype(np.float64)
    state = y / n if kind == "motion" else (y == 1).astype(np.float64)
    m, s = (float(model.mean()), float(state.mean())) if len(y) else (float("nan"), float("nan"))
    return {"model": m, "state": s, "gap": m - s}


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
