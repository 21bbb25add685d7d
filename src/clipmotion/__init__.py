"""clipmotion: CLIP-Motion rewards for robot manipulation (Dang & Edelkamp).

Importing the package registers the gymnasium ids ``clipmotion/<task>``, one per shipped
task spec (:mod:`clipmotion.experiments.gym_ids`). The registration reads only the spec
folder's file names; gymnasium imports the env's modules when one is made.
"""

__version__ = "0.1.0"


def _register_gym_ids() -> None:
    from pathlib import Path

    import gymnasium

    for path in sorted((Path(__file__).parent / "tasks" / "specs").glob("*.toml")):
        env_id = f"clipmotion/{path.stem}"
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="clipmotion.experiments.gym_ids:make_motion_env",
                kwargs={"task": path.stem},
            )


_register_gym_ids()
