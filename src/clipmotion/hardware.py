"""What this machine's CPU can do fast, for the code paths that choose a precision.

Any layer may use it: this module imports nothing of the package.

bf16 autocast pays on a CPU with bf16 matrix units (Intel AMX tiles, or AVX512-BF16); on one
without them (an AVX2-only AMD EPYC, BENCHMARKS.md) torch runs bf16 matmuls in fallback
kernels at ~1.4 GFLOP/s against fp32's ~67, so a bf16 path is many times *slower* there.
:func:`warn_if_bf16_is_slow` says so once, where a user picked bf16.
"""

from __future__ import annotations

import warnings

import torch


def cpu_has_bf16_units() -> bool:
    """Whether this CPU multiplies bf16 in hardware (AMX tiles or AVX512-BF16)."""
    return bool(torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported())


def warn_if_bf16_is_slow(
    what: str, device: torch.device | str = "cpu", *, hint: str = "use fp32 on this machine", stacklevel: int = 3
) -> bool:
    """Warn (RuntimeWarning) that ``what`` (e.g. ``"DDPGConfig.precision='bf16'"``) will run slower
    than fp32, when ``device`` is the CPU and the CPU has no bf16 units, ending with ``hint``;
    returns whether it warned. ``stacklevel`` 3 points at the caller of the function that calls this."""
    if torch.device(device).type != "cpu" or cpu_has_bf16_units():
        return False
    warnings.warn(
        f"{what} on a CPU without AMX or AVX512-BF16: torch runs bf16 matmuls in slow fallback kernels "
        f"here (many times slower than fp32, BENCHMARKS.md); {hint}",
        RuntimeWarning,
        stacklevel=stacklevel,
    )
    return True
