"""The collected frames are upright and unmirrored: the hand moves the way the camera pose says.

Through the ``corner2`` camera (at x=1.3, y=-0.2, z=1.1, looking at the table) an upright,
unmirrored view has world +z pointing up in the image and its "right" along the viewing
direction crossed with world up, ``v x z``; for this camera that is about (0.52, 0.85, 0),
so moving the hand in world +x moves it to the right in the image. A mirrored image
(``img[::-1]`` alone) would move it left; the raw, unflipped render moves it left *and*
turns +z into image-down.

The hand's pixels are found with MuJoCo's segmentation rendering through the same
:class:`FastRenderer` (and so the same flip) that renders the RGB frames.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from clipmotion.envs import make_env
from clipmotion.envs.rendering import FastRenderer, RenderConfig

SIZE = 96


def hand_geoms(model: mujoco.MjModel) -> np.ndarray:
    hand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hand")

    def under_hand(b: int) -> bool:
        while b > 0:
            if b == hand:
                return True
            b = int(model.body_parentid[b])
        return False

    return np.array([g for g in range(model.ngeom) if under_hand(int(model.geom_bodyid[g]))])


def hand_centroid(renderer: FastRenderer, env, geoms: np.ndarray) -> np.ndarray:  # noqa: ANN001
    seg = renderer.render(env.sim.data)  # (H, W, 2): object id, object type; flipped like the RGB
    mask = np.isin(seg[..., 0], geoms) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM)
    assert mask.sum() > 5, "the hand is not in view"
    rows, cols = np.nonzero(mask)
    return np.array([rows.mean(), cols.mean()])


@pytest.fixture(scope="module")
def scene():  # noqa: ANN201
    env = make_env("pick-place-v3", render={"size": SIZE, "camera": "corner2"}, seed=0)
    env.reset(seed=0)
    env.render()  # the RGB renderer exists: the fast settings are applied
    seg = FastRenderer(env.sim.model, RenderConfig(SIZE, "corner2"))
    seg._renderer.enable_segmentation_rendering()
    yield env, seg, hand_geoms(env.sim.model)
    seg.close()
    env.close()


def upright_axes(env) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """World directions an upright, unmirrored view of corner2 shows as image-right and image-up."""
    cam = mujoco.mj_name2id(env.sim.model, mujoco.mjtObj.mjOBJ_CAMERA, "corner2")
    view = -env.sim.data.cam_xmat[cam].reshape(3, 3)[:, 2]  # MuJoCo cameras look along -z
    right = np.cross(view, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return right, np.cross(right, view)


def move_hand(env, direction: np.ndarray, steps: int = 25) -> np.ndarray:  # noqa: ANN001
    start = env.sim.data.body("hand").xpos.copy()
    for _ in range(steps):
        env.step(np.array([*direction, -1.0], dtype=np.float32))
    return env.sim.data.body("hand").xpos.copy() - start


def test_plus_x_moves_the_hand_right_in_the_image(scene) -> None:  # noqa: ANN001
    env, seg, geoms = scene
    env.reset(seed=0)
    right, up = upright_axes(env)
    assert right[0] > 0.3  # for this camera, world +x has a clear image-right component ...
    assert up[0] < -0.3  # ... and, seen from above, an image-down one
    before = hand_centroid(seg, env, geoms)
    moved = move_hand(env, np.array([1.0, 0.0, 0.0]))
    assert moved[0] > 0.15 and abs(moved[1]) < 0.02 and abs(moved[2]) < 0.02
    d_row, d_col = hand_centroid(seg, env, geoms) - before
    assert d_col > 3.0, f"hand moved {d_col:.1f} px right for +x (expected right: {right})"
    assert d_row > 1.5, f"hand moved {d_row:.1f} rows for +x (expected down: up = {up})"


def test_plus_z_moves_the_hand_up_in_the_image(scene) -> None:  # noqa: ANN001
    env, seg, geoms = scene
    env.reset(seed=0)
    before = hand_centroid(seg, env, geoms)
    moved = move_hand(env, np.array([0.0, 0.0, 1.0]))
    assert moved[2] > 0.15
    d_row, d_col = hand_centroid(seg, env, geoms) - before
    assert d_row < -3.0, f"hand moved {d_row:.1f} rows for +z; image-up means fewer rows"
    assert abs(d_col) < abs(d_row)


def test_rgb_frame_is_the_rotated_raw_render(scene) -> None:  # noqa: ANN001
    """The RGB frame is the raw render turned by 180 degrees (not mirrored): both ways agree."""
    env, _, _ = scene
    env.reset(seed=0)
    frame = env.render()
    raw = mujoco.Renderer(env.sim.model, SIZE, SIZE)
    try:
        flags = mujoco.mjtRndFlag
        for flag in (flags.mjRND_SHADOW, flags.mjRND_REFLECTION, flags.mjRND_SKYBOX):
            raw.scene.flags[flag] = 0
        raw.update_scene(env.sim.data, camera="corner2")
        img = raw.render()
    finally:
        raw.close()
    np.testing.assert_array_equal(frame, img[::-1, ::-1])
    assert not np.array_equal(frame, img[::-1])  # a mirror would differ
    # the table (bright, lower half) is below the black sky of the upright image
    assert frame[: SIZE // 8].mean() < 40 and frame[-SIZE // 4 :].mean() > 60
