"""LayerNorm → SiLU as one hand-written CPU kernel, forward and backward (``DDPGConfig.fused``).

Every hidden layer of the agent is Linear → LayerNorm → SiLU. On one CPU thread the matmuls
are the smaller part of an update; the rest is LayerNorm and SiLU, forward and backward,
which torch (eager or inductor) runs as several passes over each activation. The kernel in
``layer_norm_silu.c`` does the whole layer in two passes over each row, with the
exponential inlined so that every loop vectorises (BENCHMARKS.md has the timings).

The maths, per row of ``d`` values, with ``x̂ = (x − μ)·ρ``, ``ρ = 1/√(σ² + ε)``,
``y = w·x̂ + b`` and ``out = y·s``, ``s = sigmoid(y)``:

* ``∂L/∂y = g·s·(1 + y·(1 − s))`` (SiLU's derivative), ``∂L/∂w = Σ_rows ∂L/∂y·x̂``, ``∂L/∂b = Σ_rows ∂L/∂y``;
* with ``h = w·∂L/∂y``: ``∂L/∂x = ρ·(h − mean(h) − x̂·mean(h·x̂))`` (LayerNorm's backward).

The kernel is compiled with the system C compiler (``$CC``, else ``cc``) on first use, into
``$XDG_CACHE_HOME/clipmotion/kernels`` (``~/.cache`` by default; the file name hashes the
source, the flags and this CPU's features, so a shared home never runs a kernel built for
another CPU). Where no compiler works, :func:`kernel` warns once and returns None and the
networks run torch's LayerNorm and SiLU instead, with the same results up to float rounding.
The pair is one ``torch.autograd.Function`` calling the kernel through ``ctypes``; under
autocast it takes its inputs in fp32 (as autocast runs LayerNorm). It is for eager updates
only: inside a ``torch.compile`` graph (``DDPGConfig.compile``) the networks use torch's ops,
which inductor fuses itself — measured faster there than calling this kernel from a graph.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import subprocess
import tempfile
import warnings
from importlib import resources
from pathlib import Path

import torch
from torch import Tensor

_SOURCE = "layer_norm_silu.c"
# No -ffast-math: GCC before 13 links crtfastmath into a shared library built with it, which
# turns on flush-to-zero for the whole process that loads it. Reassociation (vectorised sums)
# and errno-free rint are all the loops need.
_FLAGS = [
    "-O3", "-march=native", "-mprefer-vector-width=512", "-fno-math-errno", "-fno-trapping-math",
    "-fno-signed-zeros", "-fassociative-math", "-fPIC", "-shared",
]  # fmt: skip
_lib: ctypes.CDLL | None = None
_failed: str | None = None


def _cpu_id() -> str:
    """This CPU's model and feature flags (Linux), so that a kernel built for another CPU is not reused."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return platform.processor()
    wanted = [line for line in lines if line.startswith(("model name", "flags"))]
    return "\n".join(sorted(set(wanted)))


def cache_dir() -> Path:
    """Where built kernels are kept: ``$XDG_CACHE_HOME/clipmotion/kernels`` (``~/.cache`` by default)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "clipmotion" / "kernels"


def _build() -> ctypes.CDLL:
    source = resources.files("clipmotion.agents").joinpath(_SOURCE).read_text()
    compiler = os.environ.get("CC", "cc")
    key = hashlib.sha256("\0".join([source, compiler, *_FLAGS, _cpu_id()]).encode()).hexdigest()[:16]
    path = cache_dir() / f"layer_norm_silu-{key}.so"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
            src = Path(tmp) / _SOURCE
            src.write_text(source)
            out = Path(tmp) / path.name
            proc = subprocess.run(
                [compiler, *_FLAGS, str(src), "-o", str(out), "-lm"], capture_output=True, text=True, check=False
            )
            if proc.returncode != 0:
                raise RuntimeError(f"{compiler} failed: {proc.stderr.strip()[:500]}")
            os.replace(out, path)  # atomic: a concurrent build either sees the whole file or builds its own
    lib = ctypes.CDLL(str(path))
    ptr, i64 = ctypes.c_void_p, ctypes.c_int64
    lib.layer_norm_silu_forward.argtypes = [ptr] * 6 + [i64] * 3 + [ctypes.c_float]
    lib.layer_norm_silu_forward.restype = None
    lib.layer_norm_silu_backward.argtypes = [ptr] * 8 + [i64] * 3
    lib.layer_norm_silu_backward.restype = None
    return lib


def kernel() -> ctypes.CDLL | None:
    """The compiled kernel library, built on first call; None (after one warning) where it cannot be built."""
    global _lib, _failed
    if _lib is None and _failed is None:
        try:
            _lib = _build()
        except Exception as e:  # noqa: BLE001 - no compiler, read-only cache, odd CPU: fall back to torch ops
            _failed = f"{type(e).__name__}: {e}"
            warnings.warn(
                f"the fused LayerNorm+SiLU kernel could not be built ({_failed}); using torch's ops",
                RuntimeWarning,
                stacklevel=2,
            )
    return _lib


def available() -> bool:
    """Whether the fused kernel can run here (builds it if needed)."""
    return kernel() is not None


def _members(x: Tensor, weight: Tensor) -> tuple[int, int, int]:
    """(k, r, d): ``weight`` holds k affines of d values, ``x`` k blocks of r rows each."""
    d = x.shape[-1]
    k = weight.numel() // d
    rows = x.numel() // d
    if weight.numel() != k * d or rows % k:
        raise ValueError(f"layer_norm_silu: weight of shape {tuple(weight.shape)} does not fit x of {tuple(x.shape)}")
    return k, rows // k, d


def _run_forward(x: Tensor, weight: Tensor, bias: Tensor, eps: float) -> tuple[Tensor, Tensor, Tensor]:
    lib = kernel()
    assert lib is not None, "layer_norm_silu called without a kernel; check fused.available() first"
    x, weight, bias = x.contiguous(), weight.contiguous(), bias.contiguous()
    k, r, d = _members(x, weight)
    out, xhat = torch.empty_like(x), torch.empty_like(x)
    rstd = x.new_empty(x.shape[:-1])
    lib.layer_norm_silu_forward(
        x.data_ptr(), weight.data_ptr(), bias.data_ptr(), out.data_ptr(), xhat.data_ptr(), rstd.data_ptr(), k, r, d, eps
    )
    return out, xhat, rstd


def _run_backward(grad: Tensor, xhat: Tensor, rstd: Tensor, weight: Tensor, bias: Tensor) -> tuple[Tensor, ...]:
    lib = kernel()
    assert lib is not None
    grad, weight, bias = grad.contiguous(), weight.contiguous(), bias.contiguous()
    k, r, d = _members(xhat, weight)
    gx = torch.empty_like(xhat)
    gw, gb = torch.empty_like(weight), torch.empty_like(bias)
    lib.layer_norm_silu_backward(
        grad.data_ptr(), xhat.data_ptr(), rstd.data_ptr(), weight.data_ptr(), bias.data_ptr(),
        gx.data_ptr(), gw.data_ptr(), gb.data_ptr(), k, r, d,
    )  # fmt: skip
    return gx, gw, gb


class _LayerNormSiLU(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: Tensor, weight: Tensor, bias: Tensor, eps: float) -> Tensor:  # noqa: ANN001
        out, xhat, rstd = _run_forward(x, weight, bias, eps)
        ctx.save_for_backward(xhat, rstd, weight, bias)
        return out

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[Tensor, Tensor, Tensor, None]:  # noqa: ANN001
        gx, gw, gb = _run_backward(grad, *ctx.saved_tensors)
        return gx, gw, gb, None


def layer_norm_silu(x: Tensor, weight: Tensor, bias: Tensor, eps: float = 1e-5) -> Tensor:
    """``silu(layer_norm(x)·w + b)`` over the last axis; ``weight``/``bias`` of ``d`` or ``k·d`` values.

    ``k·d``: x's rows are k equal blocks (an ensemble's members, ``(k, B, d)``), block m
    uses the m-th affine. Computed in fp32 whatever x's dtype (as autocast runs LayerNorm).
    Needs :func:`available`.
    """
    return _LayerNormSiLU.apply(x.float(), weight.float(), bias.float(), float(eps))
