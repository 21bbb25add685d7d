"""Measure `clipmotion infer-spec` against every hand-written spec (issue 14, item 3).

For each shipped spec's env: infer a spec from E expert and R random episodes (seeds 0.. and
10000..), then score the inferred and the hand-written spec on the SAME held-out episodes
(the validation seeds: expert 100.., random 500..) with `clipmotion.data.validation.score`.

* **exact**: the same motion kinds on the same observation slices (object, target) in
  order, and the same goal object and target slices (names, thresholds, grip offsets,
  goal axes and `within` may differ);
* **as good or better**: on the held-out episodes the inferred spec meets every
  validation criterion the hand-written one meets;
* where it is not exact, the reason: the hand-written sequence's best candidate on the
  fitting episodes, and why it lost (a tie broken by the prior order, or its failures).

    nice -n 15 .venv/bin/python results/specs/infer.py --cap 300 > results/specs/infer.md
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from clipmotion.data.infer_spec import PRIOR, demonstrations, infer_spec, prior_rank
from clipmotion.data.validation import EXPERT_SEED, RANDOM_SEED, SpecValidation, episode_steps_for, rollouts, score
from clipmotion.envs import PAPER_EPISODE_STEPS
from clipmotion.tasks import TaskSpec, known_tasks, load_task, parse_spec


def signature(task: TaskSpec) -> tuple:
    """Motions as (kind, object slice, target slice) and the goal's (object, target) slices."""
    start = {name: e.start for name, e in task.entities.items()}
    motions = tuple((m.kind, start[m.object], start[m.target] if m.target else None) for m in task.motions)
    return motions, (start[task.goal.object], start[task.goal.target])


def criteria(v: SpecValidation) -> set[str]:
    """The criteria a spec meets, by name (validation's thresholds)."""
    failed = " ".join(v.failures())
    names = {
        "expert": "no successful",
        "in order": "in order",
        "agreement": "agreement",
        "precision": "precision",
        "recall": "recall",
        "random": "random actions",
    }
    return {k for k, word in names.items() if word not in failed}


def figures(v: SpecValidation) -> str:
    g = v.goal
    return f"{v.in_order:.0%} · {g.agreement:.1%} · {g.precision:.0%}/{g.recall:.0%} · {v.random_unwanted:.0%}"


def goal_text(g, name: str = "") -> str:
    """A goal predicate in a few words: ``object xz ≤ 0.05``, ``wrench z > 0``, with its
    scale and offset when it has them."""
    parts = [name, g.axes] if name else [g.axes]
    parts.append(f"> {g.above:g}" if g.above is not None else f"≤ {g.within:g}")
    if tuple(g.scale) != (1.0, 1.0, 1.0):
        parts.append(f"scale {list(g.scale)}")
    return " ".join(parts)


def why(inf, hand: TaskSpec) -> str:
    """Why the hand-written sequence was not chosen."""
    want = signature(hand)
    for rank, c in enumerate(inf.distinct(), start=1):
        if signature(parse_spec(c.doc, "-")) == want:
            v = c.validation
            if v.passed:
                return (
                    f"the hand-written sequence also passes on the fitting episodes (rank {rank}); the prior "
                    f"order prefers {_prior_words(_seq(inf.best))}"
                )
            return f"the hand-written sequence's best variant (rank {rank}) fails: {'; '.join(v.failures())}"
    kinds = [m.kind for m in hand.motions]
    if len(kinds) > 1 and kinds[0] == "reach" and hand.motions[0].object != hand.goal.object:
        return "the hand-written sequence is outside the grammar (reach of another entity than the goal object)"
    return "the hand-written sequence is not among the candidates (goal object or grammar)"


def _prior_words(seq) -> str:
    return "/".join(k or "-" for k in PRIOR[prior_rank(seq)])


def _seq(c):
    return tuple((m["motion"], m["object"], m.get("target")) for m in c.doc["motions"])


class Timeout(Exception):
    pass


PROPOSED = "Proposed by `clipmotion infer-spec"
"""The mark of a shipped spec that infer-spec proposed (names and texts by hand): not a
hand-written spec to measure the inference against."""


def hand_written() -> list[str]:
    """The shipped specs written by hand (not proposed by infer-spec)."""
    return [name for name in known_tasks() if PROPOSED not in Path(load_task(name).source).read_text()[:400]]


def unshipped_envs() -> list[str]:
    """The Metaworld v3 envs with a scripted expert that no hand-written spec names."""
    import metaworld
    from metaworld.policies import ENV_POLICY_MAP

    named = {load_task(name).env_name for name in hand_written()}
    return sorted(set(metaworld.ALL_V3_ENVIRONMENTS) & set(ENV_POLICY_MAP) - named)


def infer_unshipped(env: str, args) -> tuple[str, bool]:
    """Infer a spec for an env without a hand-written one; its table row, and whether it
    passes every criterion on the held-out episodes."""
    t0 = time.perf_counter()
    signal.alarm(args.cap)
    try:
        inf = infer_spec(env, demos=demonstrations(env, args.expert, args.random, seed=0))
        spec = inf.spec
        ex, _ = rollouts(spec, args.expert, 0, episode_steps_for(spec), EXPERT_SEED, RANDOM_SEED)
        _, rd = rollouts(spec, 0, args.random, PAPER_EPISODE_STEPS, EXPERT_SEED, RANDOM_SEED)
        v = score(spec, ex, rd)
    except Timeout:
        return f"| {env} | — | — | — | — | timed out after {args.cap} s |", False
    except ValueError as e:
        return f"| {env} | — | — | — | — | error: {e} |", False
    finally:
        signal.alarm(0)
    verdict = "passes every criterion" if v.passed else "fails: " + "; ".join(v.failures())
    if env in known_tasks():
        verdict += "; shipped (names and texts by hand)"
    row = (
        f"| {env} | {' → '.join(spec.motion_names)} | {goal_text(spec.goal, spec.goal.object)} | {figures(v)} | "
        f"{time.perf_counter() - t0:.0f} | {verdict} |"
    )
    return row, v.passed


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--expert", type=int, default=8)
    ap.add_argument("--random", type=int, default=3)
    ap.add_argument("--cap", type=int, default=120, help="seconds per task")
    ap.add_argument("--tasks", nargs="*", default=None)
    args = ap.parse_args()

    def alarm(*_):
        raise Timeout()

    signal.signal(signal.SIGALRM, alarm)
    rows, n_exact, n_good, n_pass, n_all_ge, done = [], 0, 0, 0, 0, 0
    fails = []
    t_start = time.perf_counter()
    shipped = hand_written()
    tasks = args.tasks or shipped + unshipped_envs()
    others, n_others, n_others_pass = [], 0, 0
    for name in tasks:
        if name not in shipped:
            row, passed = infer_unshipped(name, args)
            others.append(row)
            n_others += 1
            n_others_pass += passed
            print(f"{name}: {'passes' if passed else 'fails'} (no hand-written spec)", file=sys.stderr)
            continue
        hand = load_task(name)
        env = hand.env_name
        t0 = time.perf_counter()
        signal.alarm(args.cap)
        try:
            demos = demonstrations(env, args.expert, args.random, seed=0)
            inf = infer_spec(env, demos=demos)
            spec = inf.spec
            ex, _ = rollouts(hand, args.expert, 0, episode_steps_for(hand), EXPERT_SEED, RANDOM_SEED)
            _, rd = rollouts(hand, 0, args.random, PAPER_EPISODE_STEPS, EXPERT_SEED, RANDOM_SEED)
            vh, vi = score(hand, ex, rd), score(spec, ex, rd)
        except Timeout:
            rows.append(
                f"| {name} | {' → '.join(hand.motion_names)} | — | — | — | — | — | timed out after {args.cap} s |"
            )
            fails.append(f"{name}: timed out")
            continue
        except ValueError as e:
            signal.alarm(0)
            rows.append(f"| {name} | {' → '.join(hand.motion_names)} | — | — | — | — | — | error: {e} |")
            fails.append(f"{name}: {e}")
            continue
        finally:
            signal.alarm(0)
        done += 1
        exact = signature(spec) == signature(hand)
        good = criteria(vh) <= criteria(vi)
        all_ge = (
            vi.in_order >= vh.in_order
            and vi.goal.agreement >= vh.goal.agreement
            and vi.goal.precision >= vh.goal.precision
            and vi.goal.recall >= vh.goal.recall
            and vi.random_unwanted >= vh.random_unwanted
        )
        n_exact += exact
        n_good += good
        n_pass += vi.passed
        n_all_ge += all_ge
        g, hg = spec.goal, hand.goal
        goal_txt = f"{goal_text(g, g.object)} (hand: {goal_text(hg)})"
        note = "" if exact else why(inf, hand)
        if not good:
            note = (note + "; " if note else "") + "held out: " + "; ".join(vi.failures())
        if not exact or not good:
            fails.append(f"{name}: {note}")
        verdict = ("exact" if exact else "different") + (", as good or better" if good else ", WORSE")
        rows.append(
            f"| {name} | {' → '.join(hand.motion_names)} | {' → '.join(spec.motion_names)} | {goal_txt} | "
            f"{figures(vh)} | {figures(vi)} | {time.perf_counter() - t0:.0f} | {verdict}{': ' + note if note else ''} |"
        )
        print(f"{name}: {verdict}", file=sys.stderr)
    total = time.perf_counter() - t_start
    n = len(tasks) - n_others
    print("# `clipmotion infer-spec` against the hand-written specs\n")
    print(
        f"Command: `nice -n 15 .venv/bin/python results/specs/infer.py --expert {args.expert} --random {args.random}"
        f" --cap {args.cap}` ({total:.0f} s on a shared 2-core machine).\n"
    )
    print(
        f"Inferred from {args.expert} expert + {args.random} random episodes (seeds 0.., 10000..); both specs "
        f"scored on the same held-out {args.expert} expert + {args.random} random episodes (seeds 100.., 500..).\n"
    )
    print(
        f"**{n} tasks with a hand-written spec: {n_exact} recovered exactly, {n_good} as good or better "
        f"(meets every criterion the hand-written spec meets on held-out episodes), {n_pass} pass every criterion, "
        f"{n_all_ge} at least as high on every figure; {n - done} did not finish.**\n"
    )
    print("Figures: in order · goal agreement · precision/recall · random unwanted (held-out).\n")
    print("| task | hand-written | inferred | inferred goal | hand-written figures | inferred figures | s | verdict |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    if others:
        print(f"\n## The {n_others} tasks without a hand-written spec\n")
        print(
            f"Inferred and scored the same way; no hand-written spec for these passed validation. "
            f"**{n_others_pass} of {n_others} inferred specs pass every criterion on the held-out episodes.** "
            f"Those shipped in `tasks/specs/` keep the inferred motions and thresholds (the goal as Metaworld's "
            f"source states it where that agrees as well); `table.md` says why the others are not shipped.\n"
        )
        print("| env | inferred | inferred goal | inferred figures | s | verdict |")
        print("|---|---|---|---|---|---|")
        print("\n".join(others))
    print("\n## Not exact or worse\n")
    print("\n".join(f"* {f}" for f in fails) or "none")
    if others:
        print(
            f"\n**Of all {n + n_others} tasks: {n_good + n_others_pass} inferred specs match or beat the hand-written "
            f"one** ({n_good} as good or better than a shipped spec, {n_others_pass} pass every criterion where no "
            f"shipped spec does).\n"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
