"""The vectorised contact check gives exactly what Metaworld's gives: same steps, same values, same types."""

from __future__ import annotations

import numpy as np
import pytest

from clipmotion.data.policies import ExpertPolicy
from clipmotion.envs import make_env
from clipmotion.envs.contacts import touching_object, use_fast_contacts
from clipmotion.tasks import load_task

PAPER_TASKS = ["button-press-v3", "drawer-open-v3", "plate-slide-side-v3", "pick-place-v3", "push-back-v3",
               "window-close-v3"]  # fmt: skip


def _same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return type(a) is type(b) and a.dtype == b.dtype and np.array_equal(a, b)  # type: ignore[union-attr]
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return type(a) is type(b) and bool(a == b or (a != a and b != b))  # NaN == NaN here


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_fast_contacts_give_the_unmodified_env_step_for_step(task: str) -> None:
    spec = load_task(task)
    plain = make_env(task, episode_steps=500, seed=0)
    fast = use_fast_contacts(make_env(task, episode_steps=500, seed=0))
    sim = fast.unwrapped.sim
    original = type(sim).touching_object
    assert sim.touching_object.__func__ is touching_object
    expert = ExpertPolicy(spec)
    rng = np.random.default_rng(0)
    touching = steps = 0
    for episode in range(4):  # 2 noisy-expert episodes (they grasp and push), 2 random ones
        obs_p, _ = plain.reset(seed=episode)
        obs_f, _ = fast.reset(seed=episode)
        assert _same(obs_p, obs_f)
        done = False
        while not done:
            if episode < 2:
                action = np.clip(expert.act(obs_p) + rng.normal(0, 0.3, 4), -1, 1).astype(np.float32)
            else:
                action = rng.uniform(-1, 1, 4).astype(np.float32)
            obs_p, r_p, term_p, trunc_p, info_p = plain.step(action)
            obs_f, r_f, term_f, trunc_f, info_f = fast.step(action)
            assert _same(obs_p, obs_f) and _same(r_p, r_f) and term_p == term_f and trunc_p == trunc_f
            assert info_p.keys() == info_f.keys()
            for info in (info_p, info_f):  # episode statistics: their wall time "t" differs, of course
                if "episode" in info:
                    info["episode"] = {k: v for k, v in info["episode"].items() if k != "t"}
            bad = [(k, info_p[k], info_f[k]) for k in info_p if not _same(info_p[k], info_f[k])]
            assert not bad, bad
            for geom in ("objGeom", "leftpad_geom"):  # the main object, and a geom the pads touch often
                try:
                    gid = sim.data.geom(geom).id
                except KeyError:
                    continue
                want, got = original(sim, gid), sim.touching_object(gid)
                assert _same(want, got), (want, got)
                touching += bool(got)
            steps += 1
            done = term_p or trunc_p
    assert steps == 2000
    if task in ("pick-place-v3", "push-back-v3"):  # the check really saw contacts
        assert touching > 0
