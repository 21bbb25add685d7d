"""How the report names, orders, colours and counts: the rewards' labels and styles, sample counts as text."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

REWARD_ORDER = ("motion-progress", "motion-state", "motion-image-progress", "motion-image", "zsrm", "default")
REWARD_LABEL = {
    "motion-progress": "motion-progress (state, unfarmable)",
    "motion-state": "CLIP-Motion (state)",
    "motion-image-progress": "motion-image-progress (image, stages)",
    "motion-image": "CLIP-Motion (image)",
    "zsrm": "ZSRM",
    "default": "Metaworld default",
}
REWARD_COLOR = {
    "motion-progress": "C4",
    "motion-state": "C0",
    "motion-image": "C2",
    "motion-image-progress": "k",
    "zsrm": "C3",
    "default": "C1",
}
REWARD_MARKER = {
    "motion-progress": "P",
    "motion-state": "o",
    "motion-image": "s",
    "motion-image-progress": "X",
    "zsrm": "^",
    "default": "D",
}


def line_style(reward: str, i: int) -> dict[str, Any]:
    """Colour and marker of a reward's curve; markers shrink with the drawing order ``i``, so
    curves that coincide (all at 0, say) stay visible."""
    return {"color": reward_color(reward, i), "marker": REWARD_MARKER.get(reward, "o"), "ms": max(7.0 - 1.5 * i, 2.5)}


VARIANT_COLORS = ("C9", "C6", "C8", "C5", "C7")
"""Colours of labels without a fixed one (``--split`` variants), by their order: cyan, pink, olive…"""


def reward_color(reward: str, i: int) -> str:
    """A reward's fixed colour, else the ``i``-th of :data:`VARIANT_COLORS`."""
    return REWARD_COLOR.get(reward, VARIANT_COLORS[i % len(VARIANT_COLORS)])


def order_rewards(rewards: Iterable[str]) -> list[str]:
    rewards = set(rewards)
    return [r for r in REWARD_ORDER if r in rewards] + sorted(rewards - set(REWARD_ORDER))


def fmt_samples(n: int | None) -> str:
    if n is None:
        return "not reached"
    return f"{n / 1000:.0f}K" if n < 1_000_000 else f"{n / 1e6:.2f}M"


def samples_formatter():
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda x, _: f"{x / 1e6:g}M" if x >= 1e6 else f"{x / 1e3:g}K")
