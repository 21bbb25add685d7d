"""Fast offscreen rendering of a MuJoCo model on a CPU.

Metaworld's default path renders with 4x multisampling into a 640x480 offscreen buffer,
with shadows, reflections and a skybox: ~70-130 ms a frame on these CPUs. Turning those
off and sizing the buffer to the image brings it to ~8-20 ms, and rasterising in the
calling thread (Mesa's ``LP_NUM_THREADS=0``) saves another ~25% next to other work. The
settings must be made before the first render, because the GL context keeps the buffer it
was created with.

Metaworld's corner cameras come out rotated by 180 degrees; ``img[::-1, ::-1]`` turns
them upright *without* mirroring (``img[::-1]`` alone would swap left and right, which
breaks any label that depends on direction).
"""

from __future__ import annotations

import atexit
import os
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np

CAMERAS = ("corner", "corner2", "corner3", "corner4", "topview", "behindGripper", "gripperPOV")
ROTATED_CAMERAS = frozenset({"corner", "corner2", "corner3", "corner4"})
DEFAULT_CAMERA = "corner2"
"""Default camera: the whole table, the arm and the objects in view for all six paper tasks."""
"""Cameras whose raw image is rotated by 180 degrees."""


@dataclass(frozen=True)
class RenderConfig:
    """Camera image settings."""

    size: int = 128
    """Square image side in pixels (CPU-friendly default)."""
    camera: str = DEFAULT_CAMERA
    """A Metaworld camera name, one of :data:`CAMERAS`."""

    def __post_init__(self) -> None:
        if not isinstance(self.size, int) or isinstance(self.size, bool) or not 16 <= self.size <= 1024:
            raise ValueError(f"render size must be an integer in 16..1024 pixels, got {self.size!r}")
        if self.camera not in CAMERAS:
            raise ValueError(f"unknown camera {self.camera!r}; allowed: {', '.join(CAMERAS)}")

    @classmethod
    def coerce(cls, value: RenderConfig | dict | None) -> RenderConfig | None:
        if value is None or isinstance(value, RenderConfig):
            return value
        if isinstance(value, dict):
            unknown = set(value) - {"size", "camera"}
            if unknown:
                raise ValueError(f"unknown render option(s) {sorted(unknown)}; allowed: size, camera")
            return cls(**value)
        raise TypeError(f"render must be None, a dict {{size, camera}} or a RenderConfig, got {value!r}")


def _preload_triton() -> None:
    """Import triton (shipped with CUDA builds of torch) before any GL context exists.

    With torch 2.14's CUDA wheel and Mesa's EGL, importing triton *after* an EGL context
    was created segfaults the process, and ``torch.optim.Adam`` imports it lazily: a
    process that renders and then builds an optimiser (the trainer with an image reward,
    a test session) would crash. Importing it first is safe. Not installed: nothing to do.
    """
    try:
        import triton  # noqa: F401
    except ModuleNotFoundError:
        pass


def _rasterise_in_caller() -> None:
    """Ask Mesa's llvmpipe (the software GL behind ``MUJOCO_GL=egl`` without a GPU) to rasterise
    in the rendering thread instead of its default pool of one thread per core.

    Our frames are small (64-128 px) and rendered next to training on the same cores, where
    the pool's hand-offs cost more than they split: ``LP_NUM_THREADS=0`` renders the same
    pixels 1.3x faster there (``benchmarks/bench_render_threads.py``, BENCHMARKS.md). Mesa
    reads the variable when the first GL context is made, so it is set before that, and only
    if the user has not set it; a GPU driver ignores it.
    """
    os.environ.setdefault("LP_NUM_THREADS", "0")


def apply_fast_settings(model: mujoco.MjModel, size: int) -> None:
    """No multisampling, and an offscreen buffer exactly the size of the image."""
    model.vis.quality.offsamples = 0
    model.vis.global_.offwidth = size
    model.vis.global_.offheight = size


_LIVE: weakref.WeakSet[FastRenderer] = weakref.WeakSet()


def _close_all() -> None:
    # Free GL contexts while the GL backend is still up: garbage collection at exit is
    # too late. Registered after the first renderer exists, so that it runs before the
    # backend's own exit handler (atexit runs last-registered first).
    for renderer in list(_LIVE):
        renderer.close()


class FastRenderer:
    """Renders one camera of a model with the fast settings, upright and unmirrored."""

    def __init__(self, model: mujoco.MjModel, config: RenderConfig) -> None:
        self.config = config
        _preload_triton()
        _rasterise_in_caller()
        apply_fast_settings(model, config.size)
        try:
            self._renderer: mujoco.Renderer | None = mujoco.Renderer(model, height=config.size, width=config.size)
        except Exception as e:  # the GL backend is chosen when mujoco is imported, from MUJOCO_GL
            raise RuntimeError(
                f"cannot create an OpenGL context for rendering (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): {e}; "
                "on a machine without a display set MUJOCO_GL=egl before mujoco is imported "
                "(the clipmotion command line does)"
            ) from e
        flags = self._renderer.scene.flags
        for flag in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX"):
            flags[getattr(mujoco.mjtRndFlag, flag)] = 0
        self._camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, config.camera)
        if self._camera < 0:
            raise ValueError(f"model has no camera {config.camera!r}")
        self._flip = config.camera in ROTATED_CAMERAS
        if not _LIVE:
            atexit.unregister(_close_all)
            atexit.register(_close_all)
        _LIVE.add(self)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """``(size, size, 3)`` uint8 image of the current state."""
        if self._renderer is None:
            raise RuntimeError("renderer is closed")
        self._renderer.update_scene(data, camera=self._camera)
        img = self._renderer.render()
        return np.ascontiguousarray(img[::-1, ::-1]) if self._flip else img

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
