"""Metaworld's gripper-contact check without a Python loop over MuJoCo's contacts: the same result, faster.

``SawyerXYZEnv.touching_object`` (behind ``touching_main_object``, which the reward of
pick-place, push-back and ten other tasks reads every step) builds two Python lists by
iterating ``data.contact`` (one struct wrapper per contact) and sums the contact forces
of the pads' contacts with the object. :func:`touching_object` selects the same contacts
with integer masks over ``data.contact.geom1/geom2`` and sums the same ``efc_force``
entries in the same order, starting from the same ``0``, so it returns the same value of
the same type (``numpy.bool_``, or ``False`` without contacts) bit for bit;
``tests/test_fast_contacts.py`` checks whole episodes of the six paper tasks against the
unmodified env. ~0.3 ms of a 1.4 ms pick-place step (BENCHMARKS.md).

>>> env = use_fast_contacts(make_env("pick-place-v3", seed=0))      # doctest: +SKIP
"""

from __future__ import annotations

import types
from typing import Any

import gymnasium as gym


def touching_object(sim: Any, object_geom_id: int) -> bool:
    """Metaworld's ``touching_object(object_geom_id)`` of ``sim`` (a ``SawyerXYZEnv``), vectorised."""
    data = sim.data
    contact = data.contact
    g1, g2 = contact.geom1, contact.geom2
    on_object = (g1 == object_geom_id) | (g2 == object_geom_id)
    forces = []
    for pad in ("leftpad_geom", "rightpad_geom"):
        pad_id = data.geom(pad).id
        addresses = contact.efc_address[on_object & ((g1 == pad_id) | (g2 == pad_id))]
        # Python's sum over numpy float64 scalars from 0, in contact order: Metaworld's own arithmetic
        forces.append(sum(data.efc_force[a] for a in addresses))
    return 0 < forces[0] and 0 < forces[1]


def use_fast_contacts(env: gym.Env) -> gym.Env:
    """``env`` (from :func:`~clipmotion.envs.make_env`, any wrappers on top) with :func:`touching_object`
    bound on its Metaworld env; returns ``env``. An env without Metaworld's method is left as it is."""
    sim = getattr(env.unwrapped, "sim", None)
    if sim is not None and callable(getattr(sim, "touching_object", None)):
        sim.touching_object = types.MethodType(touching_object, sim)
    return env


__all__ = ["touching_object", "use_fast_contacts"]
