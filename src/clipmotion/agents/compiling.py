"""``torch.compile`` of one loss function, paid once, timed, and eager where it cannot be had.

>>> loss_fn = CompiledOnce(agent.critic_loss, "critic_loss")  # doctest: +SKIP
>>> loss = loss_fn(batch, noise)[0]   # first call traces and compiles (seconds), later calls run the graph
>>> loss_fn.seconds                   # compile time, None before the first call          # doctest: +SKIP

Inductor on a CPU needs a C++ compiler; where compiling fails for that or any other reason,
the first call warns once and the function runs eagerly from then on, with the same results.
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable
from typing import Any

import torch

log = logging.getLogger(__name__)


class CompiledOnce:
    """``fn`` compiled on its first call (``dynamic=False``: fixed batch shapes); eager if that fails."""

    def __init__(self, fn: Callable[..., Any], name: str) -> None:
        self.fn = fn
        self.name = name
        self.seconds: float | None = None
        """Wall time of the first call, i.e. tracing + compiling (+ one run); None before it."""
        self.compiled = False
        """True once the compiled graph is in use; False before the first call or after a fallback."""
        self._run: Callable[..., Any] | None = None

    def __call__(self, *args: Any) -> Any:
        if self._run is not None:
            return self._run(*args)
        t0 = time.perf_counter()
        try:
            compiled = torch.compile(self.fn, dynamic=False)
            out = compiled(*args)
        except Exception as e:  # noqa: BLE001 - any backend failure (no compiler, unsupported op) means eager
            first_line = next(iter(str(e).splitlines()), "")
            warnings.warn(
                f"torch.compile of {self.name} failed ({type(e).__name__}: {first_line}); running it eagerly",
                RuntimeWarning,
                stacklevel=2,
            )
            self._run = self.fn
            self.seconds = time.perf_counter() - t0
            return self.fn(*args)
        self.seconds = time.perf_counter() - t0
        self.compiled = True
        self._run = compiled
        log.info("compiled %s in %.1f s", self.name, self.seconds)
        return out
