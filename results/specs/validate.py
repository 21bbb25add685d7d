"""The table of every Metaworld v3 MT50 task: its shipped spec checked on expert rollouts.

    nice -n 15 .venv/bin/python results/specs/validate.py [--expert 10] [--random 4] > results/specs/table.md

Each shipped spec is scored by ``clipmotion.data.validation.validate_spec`` (the function
behind ``tests/test_mt50_specs.py``) on more episodes than the test uses; the tasks with no
spec are listed with the reason. The output is the Markdown table of results/specs/README.md.
"""

from __future__ import annotations

import argparse
import time

import metaworld

from clipmotion.data.validation import validate_spec
from clipmotion.envs import PAPER_EPISODE_STEPS
from clipmotion.tasks import known_tasks, load_task

NO_SPEC = {
    "assembly-v3": (
        "success needs two conditions at once, |(peg - nut center)[xy]| < 0.02 and nut center below the peg top, "
        "of the nut's centre, a point the observation lacks (it gives RoundNut-8 on the rim): one goal predicate "
        "cannot state both. `infer-spec` proposes |nut + [-0.14, 0, 0.05] - goal| <= 0.05, which agrees on 100% "
        "of the held-out steps (`infer.md`), but it is a proxy of the test: the centre's offset from the observed "
        "point turns with the wrench, and a 5 cm sphere is not a 2 cm alignment, so it is not shipped"
    ),
    "door-open-v3": (
        "reach → push → goal tried (the hand pushes the handle from its +x side, aiming 5 cm past it): 75% in "
        "order on 8 episodes, the expert touches the handle on its way down and approaches it again; "
        "`infer-spec`'s best is 38% in order"
    ),
    "stick-pull-v3": (
        "success also needs the stick inserted in the thermos handle (the stick's end, a point the observation "
        "lacks): the distance alone gives 77% goal precision, and reach → grasp → move → pull is 0% in order; "
        "`infer-spec`'s best has 67% goal precision"
    ),
}


def pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--expert", type=int, default=10, help="expert episodes per task")
    p.add_argument("--random", type=int, default=4, help="random episodes per task")
    args = p.parse_args()
    shipped = set(known_tasks())
    rows, passed, t0 = [], 0, time.time()
    for env in sorted(metaworld.ALL_V3_ENVIRONMENTS):
        if env not in shipped:
            rows.append(f"| {env} | — | — | — | — | — | — | — | no spec: {NO_SPEC.get(env, 'not attempted yet')} |")
            continue
        spec = load_task(env)
        v = validate_spec(spec, args.expert, args.random)
        passed += v.passed
        g = v.goal
        within100 = pct(v.expert_success_within(PAPER_EPISODE_STEPS))
        success = pct(v.expert_success_rate) + (
            f" ({within100} in 100)" if v.episode_steps != PAPER_EPISODE_STEPS else ""
        )
        motions = " → ".join(v.motions)
        status = "pass" if v.passed else "FAIL: " + "; ".join(v.failures())
        rows.append(
            f"| {env} | {motions} | {v.episode_steps} | {success} | {pct(v.in_order)} ({pct(v.in_order_strict)}) "
            f"| {100 * g.agreement:.1f}% | {100 * g.precision:.1f}% / {100 * g.recall:.1f}% "
            f"| {pct(v.random_unwanted)} | {status} |"
        )
    print(
        f"{len(shipped)} of {len(metaworld.ALL_V3_ENVIRONMENTS)} tasks have a spec; {passed} pass on "
        f"{args.expert} expert and {args.random} random episodes each ({time.time() - t0:.0f} s).\n"
    )
    print(
        "| task | motions | steps | expert success | in order (whole episode) | goal agreement "
        "| precision / recall | random unwanted | status |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
