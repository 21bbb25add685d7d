"""Fine-tuning on a small real dataset, checkpoints, resume, the image rewards and the CLIs.

One small dataset of real rendered drawer-open episodes (32 px, written by the data
package's ``collect``) and one fine-tuned small model are shared by the whole module.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import torch

from clipmotion.cli import main
from clipmotion.data.collect import CollectConfig, collect
from clipmotion.envs import MotionReward, RenderConfig, make_env
from clipmotion.rewards import NO_LABEL, MotionLabeller, Transitions, make_reward
from clipmotion.tasks import load_task
from clipmotion.vision import load_model, read_card
from clipmotion.vision.checkpoint import save_model
from clipmotion.vision.datasets import read_split
from clipmotion.vision.model import ImageCLIP, ModelConfig, PretrainedSource, tokenizer
from clipmotion.vision.train import FinetuneConfig, evaluate_split, finetune

torch.set_num_threads(1)
TASK = load_task("drawer-open-v3")
SIZE = 32
VAL = 0.25
CONFIG = FinetuneConfig(kind="motion", arch="small", image_size=SIZE, epochs=5, batch_size=32, seed=0)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("vision") / "drawer"
    collect(
        CollectConfig(task=TASK.name, samples=1600, image_size=SIZE, episodes_per_shard=4, seed=0), out, progress=False
    )
    return out


@pytest.fixture(scope="module")
def splits(data_dir):
    return read_split(data_dir, TASK, "train", VAL, 0), read_split(data_dir, TASK, "val", VAL, 0)


@pytest.fixture(scope="module")
def trained(splits, tmp_path_factory):
    train, val = splits
    out = tmp_path_factory.mktemp("ckpt") / "drawer.safetensors"
    torch.manual_seed(CONFIG.seed)
    init = ImageCLIP.build(ModelConfig("small", SIZE, 2), train.render, PretrainedSource("none"))
    tokens = tokenizer("small")(["an unwanted motion of the robot arm", *TASK.descriptions])
    before = evaluate_split(init, tokens, val, TASK, "motion")
    clf = finetune(
        TASK,
        train,
        val,
        out,
        CONFIG,
        progress=False,
        log=lambda s: None,
        data_meta={"val_fraction": VAL, "split_seed": 0},
    )
    return out, clf, before


def test_split_is_by_episode_and_labels_are_the_state_labels(splits):
    train, val = splits
    assert set(train.episodes.tolist()).isdisjoint(val.episodes.tolist())
    assert len(np.unique(val.episodes)) == 4 and len(train) + len(val) == 1600
    assert train.render == RenderConfig(SIZE, "corner2")
    assert set(np.unique(train.labels)) <= set(range(TASK.n + 1)) and len(np.unique(train.labels)) == TASK.n + 1


def test_finetune_lowers_the_loss_and_beats_the_majority_class_on_held_out_episodes(trained):
    _, clf, before = trained
    history = clf.card.training["history"]
    assert len(history) == CONFIG.epochs
    assert history[-1]["train_loss"] < 0.6 * history[0]["train_loss"]
    last = history[-1]
    assert last["val_loss"] < before["loss"]  # held-out loss below the untrained model's
    assert last["val_accuracy"] > last["val_majority_rate"] + 0.05
    # the majority-class predictor's macro-F1 over the classes present is at most 1/3 here
    assert last["val_macro_f1"] > 0.45


def test_save_load_gives_identical_predictions(trained, splits):
    path, clf, _ = trained
    _, val = splits
    o, o2 = val.pairs(np.arange(len(val)))
    again = load_model(path, task=TASK)
    np.testing.assert_array_equal(again.similarities(o, o2), clf.similarities(o, o2))
    assert np.array_equal(again.predict(o, o2), clf.predict(o, o2))
    card = read_card(path)
    assert card.task_name == TASK.name and card.pretrained.random_init and card.model.image_size == SIZE
    assert card.spec_text == open(TASK.source).read()
    assert card.training["epochs_done"] == CONFIG.epochs


def test_scoring_a_model_left_in_training_mode_uses_eval_mode(trained, splits, potential):
    """The towers' BatchNorm layers use the batch's statistics in training mode: a classifier or a
    potential whose model was left training (after fine-tuning) still scores as in eval mode, and
    is in eval mode afterwards; scoring one pair at a time gives the batch's scores (no batch
    statistics)."""
    from clipmotion.vision.potential import load_potential

    path, _, _ = trained
    _, val = splits
    o, o2 = val.pairs(np.arange(8))
    clf = load_model(path, task=TASK)
    expected = clf.similarities(o, o2)
    text = clf.text_features()
    training = copy.deepcopy(clf.model).train()  # a forward pass in training mode moves BatchNorm's running stats
    with torch.no_grad():
        in_training = (training.encode_image(training.pixels(o, o2)) @ text.T).numpy()
    assert not np.allclose(in_training, expected, atol=1e-4), "training mode must differ, or this checks nothing"
    clf.model.train()
    np.testing.assert_allclose(clf.similarities(o, o2), expected, rtol=1e-5, atol=1e-6)
    assert not any(m.training for m in clf.model.modules())
    one_by_one = np.concatenate([clf.similarities(o[i : i + 1], o2[i : i + 1], batch_size=1) for i in range(len(o))])
    np.testing.assert_allclose(one_by_one, expected, rtol=1e-4, atol=1e-5)
    psi, _ = load_potential(potential, TASK)
    expected_psi = psi.predict(o2)
    psi.train()
    np.testing.assert_allclose(psi.predict(o2), expected_psi, rtol=1e-5, atol=1e-6)
    assert not any(m.training for m in psi.modules())


def test_checkpoint_errors_are_clear(trained, tmp_path):
    path, clf, _ = trained
    with pytest.raises(FileNotFoundError, match="checkpoint not found"):
        load_model(tmp_path / "nope.safetensors")
    with pytest.raises(ValueError, match="trained for task 'drawer-open-v3', not 'pick-place-v3'"):
        load_model(path, task=load_task("pick-place-v3"))
    with pytest.raises(ValueError, match="a 'motion' image model, but a 'zsrm'"):
        load_model(path, kind="zsrm")
    with pytest.raises(ValueError, match="trained with config 'clipmotion-small', not 'RN50'"):
        load_model(path, arch="RN50")
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="not a clipmotion image-model checkpoint"):
        load_model(bad)
    # weights of another config under this card
    other = ImageCLIP.build(ModelConfig("small", 64, 1), clf.card.render, PretrainedSource("none"))
    mixed = tmp_path / "mixed.safetensors"
    save_model(mixed, other, clf.card)
    with pytest.raises(ValueError, match="weights do not fit config"):
        load_model(mixed)


def test_resume_continues_and_refuses_another_config(splits, tmp_path):
    train, val = splits
    out = tmp_path / "r.safetensors"
    one = FinetuneConfig(image_size=SIZE, epochs=1, batch_size=32, pairs_per_epoch=64)
    finetune(TASK, train, val, out, one, progress=False, log=lambda s: None)
    two = FinetuneConfig(image_size=SIZE, epochs=2, batch_size=32, pairs_per_epoch=64)
    clf = finetune(TASK, train, val, out, two, resume=True, progress=False, log=lambda s: None)
    hist = clf.card.training["history"]
    assert [h["epoch"] for h in hist] == [1, 2] and clf.card.training["epochs_done"] == 2
    with pytest.raises(ValueError, match="cannot resume: the checkpoint's model config"):
        finetune(
            TASK,
            train,
            val,
            out,
            FinetuneConfig(image_size=64, epochs=3, pairs_per_epoch=64),
            resume=True,
            progress=False,
            log=lambda s: None,
        )
    with pytest.raises(FileNotFoundError, match="no resume state"):
        finetune(TASK, train, val, tmp_path / "fresh.safetensors", two, resume=True, progress=False)


def test_motion_image_reward_labels_by_argmax_and_rewards_i_over_n(trained, splits):
    path, clf, _ = trained
    _, val = splits
    import clipmotion.vision  # noqa: F401  (registers the rewards, as the trainer does)

    reward = make_reward("motion-image", TASK, model=str(path))
    assert reward.needs_frames and reward.render_config == RenderConfig(SIZE, "corner2")
    idx = np.arange(100)
    o, o2 = val.pairs(idx)
    batch = Transitions(obs=np.zeros((100, 39)), next_obs=np.zeros((100, 39)), frames=o, next_frames=o2)
    labels = reward.labels(batch)
    np.testing.assert_array_equal(labels, clf.similarities(o, o2).argmax(1))
    np.testing.assert_allclose(reward.rewards(batch), labels / TASK.n)
    with pytest.raises(ValueError, match="needs frames in the batch"):
        reward.rewards(Transitions(obs=batch.obs, next_obs=batch.next_obs, next_frames=o2))
    with pytest.raises(ValueError, match="trained for task"):
        make_reward("motion-image", load_task("pick-place-v3"), model=str(path))


def test_min_confidence_labels_the_unsure_pairs_unwanted():
    """``motion_labels``: the arg-max class, 0 where its softmax(τ·cos) probability is below the
    threshold; ``choose_min_confidence`` takes the grid's threshold with the smallest reward gap."""
    from clipmotion.vision.metrics import choose_min_confidence, motion_labels, reward_agreement

    # τ = ln 9: a row (0, 1, 1) has probabilities (1/19, 9/19, 9/19); (0, 0, 1) has (1/11, 1/11, 9/11)
    tau = float(np.log(9.0))
    sims = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(motion_labels(sims, tau), [2, 1, 0, 0])  # ties: the first class
    np.testing.assert_array_equal(motion_labels(sims, tau, 0.3), [2, 1, 0, 0])  # 9/19 ≈ 0.47 is sure enough
    np.testing.assert_array_equal(motion_labels(sims, tau, 0.5), [2, 0, 0, 0])
    np.testing.assert_array_equal(motion_labels(sims, tau, 0.85), [0, 0, 0, 0])
    state = np.array([0, 0, 0, 0])  # the state labeller: all unwanted
    assert reward_agreement("motion", sims, state, 2, tau)["gap"] == pytest.approx(0.75 / 2)
    assert reward_agreement("motion", sims, state, 2, tau, 0.5)["gap"] == pytest.approx(0.25)
    assert choose_min_confidence(sims, state, 2, tau) == 0.85  # the first grid point where both calls go
    assert choose_min_confidence(sims, np.array([2, 1, 0, 0]), 2, tau) == 0.0  # already exact: no threshold
    assert choose_min_confidence(sims, np.array([2, 0, 0, 0]), 2, tau, grid=(0.0, 0.5, 0.6)) == 0.5
    with pytest.raises(ValueError, match="at least one labelled pair"):
        choose_min_confidence(sims[:0], state[:0], 2, tau)


def test_motion_image_reward_with_min_confidence_pays_nothing_for_unsure_pairs(trained, splits):
    path, clf, _ = trained
    _, val = splits
    import clipmotion.vision  # noqa: F401
    from clipmotion.vision.metrics import motion_labels

    o, o2 = val.pairs(np.arange(200))
    sims = clf.similarities(o, o2)
    tau = clf.model.temperature.item()
    z = np.exp(tau * (sims - sims.max(1, keepdims=True)))
    top = 1.0 / z.sum(1)
    threshold = float(np.median(top[sims.argmax(1) > 0]))  # half of the non-unwanted calls are unsure
    reward = make_reward("motion-image", TASK, model=str(path), min_confidence=threshold)
    batch = Transitions(obs=np.zeros((200, 39)), next_obs=np.zeros((200, 39)), frames=o, next_frames=o2)
    labels = reward.labels(batch)
    np.testing.assert_array_equal(labels, motion_labels(sims, tau, threshold))
    changed = labels != sims.argmax(1)
    assert changed.any() and (labels[changed] == 0).all()  # only ever lowered to unwanted
    np.testing.assert_allclose(reward.rewards(batch), labels / TASK.n)
    for bad in (1.0, -0.1, "0.5", True):
        with pytest.raises(ValueError, match="'min_confidence' must be a number in \\[0, 1\\)"):
            make_reward("motion-image", TASK, model=str(path), min_confidence=bad)


def no_bf16_units(monkeypatch) -> None:
    """Make this CPU report no AMX / AVX512-BF16 (clipmotion.hardware), whatever it has."""
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False)


def test_bf16_scoring_agrees_with_fp32(trained, splits, monkeypatch):
    """``precision="bf16"`` (autocast on the CPU's matrix units) moves similarities by bf16 rounding
    only: the same labels on nearly every pair, and the reward option reaches the classifier (and
    warns on a CPU without bf16 units, where it is slower than fp32)."""
    path, clf, _ = trained
    o, o2 = splits[1].pairs(np.arange(200))
    fp32 = clf.similarities(o, o2)
    bf16 = clf.similarities(o, o2, precision="bf16")
    assert bf16.dtype == np.float32 and bf16.shape == fp32.shape
    diff = np.abs(bf16 - fp32)
    # bf16 rounding: mean 0.008, max 0.052 measured on an AMD EPYC with AVX512-BF16 (2026-12-24)
    assert diff.mean() < 0.02 and diff.max() < 0.1
    margin = np.sort(fp32, axis=1)[:, -1] - np.sort(fp32, axis=1)[:, -2]
    clear = margin > 0.05  # pairs whose arg-max is not a near-tie
    assert clear.sum() > 20
    assert (bf16.argmax(1) == fp32.argmax(1))[clear].mean() >= 0.95
    no_bf16_units(monkeypatch)
    with pytest.warns(RuntimeWarning, match="'motion-image' reward's precision='bf16' on a CPU without AMX"):
        reward = make_reward("motion-image", TASK, model=str(path), precision="bf16")
    batch = Transitions(obs=np.zeros((200, 39)), next_obs=np.zeros((200, 39)), frames=o, next_frames=o2)
    np.testing.assert_array_equal(reward.labels(batch), bf16.argmax(1))
    with pytest.raises(ValueError, match="precision must be one of fp32, bf16, got 'fp16'"):
        make_reward("motion-image", TASK, model=str(path), precision="fp16")
    with pytest.raises(ValueError, match="precision must be one of fp32, bf16"):
        clf.similarities(o, o2, precision="int8")


def test_building_or_running_an_image_reward_leaves_the_thread_count_alone(trained, splits):
    """``threads`` applies while the model scores a batch; the process keeps its own setting."""
    path, clf, _ = trained
    o, o2 = splits[1].pairs(np.arange(8))
    batch = Transitions(obs=np.zeros((8, 39)), next_obs=np.zeros((8, 39)), frames=o, next_frames=o2)
    before = torch.get_num_threads()
    reward = make_reward("motion-image", TASK, model=str(path), threads=before + 1)
    assert torch.get_num_threads() == before
    np.testing.assert_array_equal(reward.labels(batch), clf.similarities(o, o2).argmax(1))
    assert torch.get_num_threads() == before


def test_motion_image_reward_in_the_wrapper_matches_the_model_on_rendered_frames(trained):
    path, clf, _ = trained
    reward = make_reward("motion-image", TASK, model=str(path))
    env = MotionReward(make_env(TASK, render=reward.render_config, seed=3), reward=reward)
    try:
        env.reset(seed=3)
        prev = env.env.render()
        rng = np.random.default_rng(0)
        for _ in range(5):
            _, r, _, _, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
            frame = env.env.render()
            assert r == clf.predict(prev[None], frame[None])[0] / TASK.n
            prev = frame
    finally:
        env.close()


def test_zsrm_goal_classifier_and_reward_formula(splits, data_dir, tmp_path, capsys):
    train, val = splits
    out = tmp_path / "zsrm.safetensors"
    config = FinetuneConfig(kind="zsrm", image_size=SIZE, epochs=2, batch_size=32, pairs_per_epoch=320)
    clf = finetune(TASK, train, val, out, config, progress=False, log=lambda s: None)
    assert clf.card.model.frames == 1 and clf.names == ("not-goal", "goal")
    assert clf.model.clip.visual.conv1.in_channels == 3  # a standard 3-channel CLIP
    hist = clf.card.training["history"]
    assert hist[-1]["train_loss"] < hist[0]["train_loss"]
    reward = make_reward("zsrm", TASK, model=str(out))
    o, o2 = val.pairs(np.arange(64))
    batch = Transitions(obs=np.zeros((64, 39)), next_obs=np.zeros((64, 39)), frames=None, next_frames=o2)
    r = reward.rewards(batch)  # from o' only: no frames before the action needed
    sim = clf.similarities(o2)
    tau = clf.model.temperature.item()
    np.testing.assert_allclose(r, 1 / (1 + np.exp(-tau * (sim[:, 1] - sim[:, 0]))), rtol=1e-5)
    assert ((r >= 0) & (r <= 1)).all()
    np.testing.assert_array_equal(reward.labels(batch), np.full(64, NO_LABEL))
    np.testing.assert_array_equal(reward.goal(batch), sim.argmax(1) == 1)
    cos = make_reward("zsrm", TASK, model=str(out), score="cosine").rewards(batch)
    np.testing.assert_allclose(cos, sim[:, 1], rtol=1e-6)
    with pytest.raises(ValueError, match="a 'zsrm' image model, but a 'motion'"):
        make_reward("motion-image", TASK, model=str(out))
    assert main(["eval-model", "--model", str(out), "--data", str(data_dir), "--min-confidence", "0.5"]) == 2
    assert "--min-confidence is an option of motion models" in capsys.readouterr().err


def test_cli_finetune_and_eval_model(data_dir, tmp_path, capsys):
    out = tmp_path / "cli.safetensors"
    rc = main(
        [
            "finetune",
            "--task",
            TASK.name,
            "--data",
            str(data_dir),
            "--out",
            str(out),
            "--image-size",
            "32",
            "--epochs",
            "1",
            "--pairs-per-epoch",
            "64",
            "--batch-size",
            "32",
            "--val-fraction",
            "0.25",
            "--no-progress",
            "--reversed-pairs",
            "--precision",
            "bf16",
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "RANDOMLY INITIALISED" in text and "val:" in text
    assert "(1200 of them reversed)" in text and "(bf16 autocast)" in text
    rc = main(["eval-model", "--model", str(out), "--data", str(data_dir), "--out-dir", str(tmp_path / "ev")])
    assert rc == 0
    doc = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert doc["split"] == "val" and doc["val_fraction"] == 0.25 and doc["n"] == 400
    assert set(doc["per_policy"]) <= {"expert", "noisy", "random"} and len(doc["per_class"]) == TASK.n + 1
    assert np.array(doc["confusion"]).sum() == 400
    assert (tmp_path / "ev" / "confusion.png").stat().st_size > 1000
    assert main(["eval-model", "--model", str(tmp_path / "missing.safetensors"), "--data", str(data_dir)]) == 2
    assert "checkpoint not found" in capsys.readouterr().err


def test_eval_model_reports_agent_episodes_and_the_reward_gap(trained, data_dir, tmp_path, capsys):
    """``--agent-data``: a dataset collected from a training run's agent, evaluated next to the
    validation split, with the mean per-step reward of the model against the state labeller's."""
    from clipmotion.agents import DDPGConfig
    from clipmotion.experiments.trainer import TrainConfig, Trainer
    from clipmotion.vision.metrics import reward_agreement

    path, clf, _ = trained
    run = tmp_path / "agent-run"
    cfg = TrainConfig(task=TASK.name, steps=200, episode_steps=50, updates_per_episode=2, warmup_samples=100,
                      batch_size=32, eval_every=200, eval_episodes=1, eval_horizon=50,
                      agent=DDPGConfig(hidden_dim=32, feature_dim=16))  # fmt: skip
    trainer = Trainer.create(cfg, run)
    trainer.train()
    trainer.close()
    agent_data = tmp_path / "agent-data"
    collect(CollectConfig(task=TASK.name, samples=200, image_size=SIZE, episode_steps=50, episodes_per_shard=2,
                          seed=1, policy_mix=f"agent:{run}=1"), agent_data, progress=False)  # fmt: skip
    out = tmp_path / "ev"
    assert main(["eval-model", "--model", str(path), "--data", str(tmp_path / "none"), "--out-dir", str(out)]) == 2
    rc = main(["eval-model", "--model", str(path), "--data", str(data_dir), "--agent-data", str(agent_data),
               "--out-dir", str(out)])  # fmt: skip
    assert rc == 0
    doc = json.loads((out / "metrics.json").read_text())
    doc_before_accuracy = doc["accuracy"]  # the arg-max's: the sweep's first row
    agent = doc["agent_episodes"]
    assert agent["n"] == 200 and agent["episodes"] == 4 and agent["split"] == "all"
    assert set(agent["per_policy"]) == {f"agent:{run}"}
    for part in (doc, agent):
        r = part["reward"]
        assert 0 <= r["model"] <= 1 and 0 <= r["state"] <= 1 and r["gap"] == pytest.approx(r["model"] - r["state"])
    text = capsys.readouterr().out
    assert "-- agent episodes" in text and "mean reward per step: model" in text
    assert doc["min_confidence"] == {"value": 0.0, "chosen_on": "given"}
    # --min-confidence val: the threshold is chosen on the validation split, then used on both
    rc = main(["eval-model", "--model", str(path), "--data", str(data_dir), "--agent-data", str(agent_data),
               "--out-dir", str(out), "--min-confidence", "val"])  # fmt: skip
    assert rc == 0
    doc = json.loads((out / "metrics.json").read_text())
    chosen = doc["min_confidence"]["value"]
    assert doc["min_confidence"]["chosen_on"] == f"the val split of {data_dir}"
    sweep = doc["confidence_sweep"]
    assert [row["min_confidence"] for row in sweep["split"]][:3] == [0.0, 0.05, 0.1] and len(sweep["split"]) == 20
    assert abs(doc["reward"]["gap"]) == min(abs(row["gap"]) for row in sweep["split"])
    at = {row["min_confidence"]: row for row in sweep["agent_episodes"]}[chosen]
    assert doc["agent_episodes"]["reward"]["gap"] == pytest.approx(at["gap"])
    assert doc["agent_episodes"]["macro_f1"] == pytest.approx(at["macro_f1"])
    assert sweep["split"][0]["accuracy"] == pytest.approx(doc_before_accuracy)
    for bad in ("high", "1.5"):
        assert main(["eval-model", "--model", str(path), "--data", str(data_dir), "--min-confidence", bad]) == 2
        assert "--min-confidence must be 'val' or a number in [0, 1)" in capsys.readouterr().err
    # the gap is the reward formula's: arg-max / n against label / n; ZSRM's goal probability against 1[goal]
    sims = np.array([[0.9, 0.1, 0.0], [0.0, 0.2, 0.8]])
    assert reward_agreement("motion", sims, np.array([0, 0]), 2, 1.0) == {"model": 0.5, "state": 0.0, "gap": 0.5}
    z = reward_agreement("zsrm", np.array([[0.0, 0.0]]), np.array([1]), 1, 10.0)
    assert z == {"model": 0.5, "state": 1.0, "gap": -0.5}


def _refresh_run(path, tmp_path, name: str, steps: int):
    """A tiny motion-image training run whose reward refreshes every 100 samples."""
    from clipmotion.agents import DDPGConfig
    from clipmotion.experiments.trainer import TrainConfig, Trainer

    options = {"model": str(path), "refresh_every": 100, "refresh_steps": steps, "refresh_batch_size": 16}
    log = tmp_path / name / "refresh.csv"  # the trainer's default: the run folder
    if steps:
        options["refresh_log"] = str(log := tmp_path / f"{name}.csv")
    cfg = TrainConfig(task=TASK.name, reward="motion-image", reward_options=options, steps=300, episode_steps=50,
                      updates_per_episode=2, warmup_samples=100, batch_size=32, eval_every=300, eval_episodes=1,
                      eval_horizon=50, agent=DDPGConfig(hidden_dim=32, feature_dim=16))  # fmt: skip
    trainer = Trainer.create(cfg, tmp_path / name)
    trainer.train()
    reward = trainer.sampler.workers[0].reward_model  # the instance that scored the episodes
    trainer.close()
    if not steps:  # the default log path is not written into the run's config
        assert "refresh_log" not in trainer.run.read_config()["reward_options"]
    return reward, log.read_text().splitlines()


def test_on_policy_refresh_measures_the_agents_transitions_then_fine_tunes(trained, tmp_path):
    from clipmotion.vision.refresh import REFRESH_FIELDS

    path, _, _ = trained
    original = load_model(path, task=TASK).model.state_dict()
    refreshed, lines = _refresh_run(path, tmp_path, "refresh", steps=3)
    assert lines[0].split(",") == list(REFRESH_FIELDS)
    rows = refreshed.refresher.history
    assert [r["samples"] for r in rows] == [100, 200, 300] and [r["pairs"] for r in rows] == [100, 100, 100]
    assert [r["pool"] for r in rows] == [100, 200, 300] and len(lines) == 1 + 3
    for r in rows:
        assert 0 <= r["accuracy"] <= 1 and np.isfinite(r["loss"])
        assert r["reward_gap"] == pytest.approx(r["model_reward"] - r["state_reward"])
    changed = refreshed.classifier.model.state_dict()
    assert any(not torch.equal(changed[k], original[k]) for k in original)  # the scoring model was fine-tuned
    assert refreshed.classifier.model.clip.token_embedding.weight.equal(original["clip.token_embedding.weight"])

    measured, _ = _refresh_run(path, tmp_path, "measure", steps=0)  # the "without refresh" arm
    assert len(measured.refresher.history) == 3 and np.isnan(measured.refresher.history[0]["loss"])
    kept = measured.classifier.model.state_dict()
    assert all(torch.equal(kept[k], original[k]) for k in original)
    # the first chunk was scored by the same, untouched model in both runs
    assert measured.refresher.history[0]["accuracy"] == rows[0]["accuracy"]
    # only the fine-tuning reads the frames: a measure-only pool keeps the labels alone
    assert measured.refresher._frames == [] and len(refreshed.refresher._frames) == 300


def test_a_refreshing_run_resumed_from_a_checkpoint_is_the_uninterrupted_run(trained, tmp_path):
    """Killed after its checkpoint at 200 samples, a run whose reward fine-tunes itself resumes with the
    fine-tuned weights, optimiser, pool and log window, and ends as the run that was never stopped."""
    import shutil

    from clipmotion.agents import DDPGConfig
    from clipmotion.experiments.run_dir import CheckpointError, RunDir
    from clipmotion.experiments.trainer import TrainConfig, Trainer

    path, _, _ = trained
    options = {
        "model": str(path),
        "refresh_every": 150,
        "refresh_steps": 3,
        "refresh_batch_size": 16,
        "refresh_confidence": True,
    }  # the chosen threshold and the held-out pairs resume too
    cfg = TrainConfig(task=TASK.name, reward="motion-image", reward_options=options, steps=300, episode_steps=50,
                      updates_per_episode=2, warmup_samples=100, batch_size=32, eval_every=100, eval_episodes=1,
                      eval_horizon=50, keep_replay=2, agent=DDPGConfig(hidden_dim=32, feature_dim=16))  # fmt: skip
    whole = Trainer.create(cfg, tmp_path / "whole")
    whole.train()
    final_weights = whole.sampler.workers[0].reward_model.classifier.model.state_dict()
    whole.close()
    ckpts = tmp_path / "whole" / "checkpoints"
    assert sorted(p.name for p in (ckpts / "ckpt-000000200").iterdir()) == [
        "agent.pt", "replay.npz", "reward-0.pt", "state.json"]  # fmt: skip
    assert not (ckpts / "ckpt-000000100" / "reward-0.pt").exists()  # pruned with the replay buffer

    crashed = tmp_path / "crashed"  # the same run, killed after its checkpoint at 200 samples
    shutil.copytree(tmp_path / "whole", crashed)
    shutil.rmtree(crashed / "checkpoints" / "ckpt-000000300")
    (crashed / "checkpoints" / "latest").write_text("ckpt-000000200")
    log = crashed / "refresh.csv"
    log.write_text(log.read_text() + "9,999,1,1,1,1,1,1,0,1,3,0\n")  # a row written after the checkpoint
    resumed = Trainer.resume(crashed)
    # the log is cut back to the checkpoint's refreshes: one, at 150 samples, with 50 samples pending
    assert [line.split(",")[1] for line in log.read_text().splitlines()[1:]] == ["150"]
    resumed.train()
    weights = resumed.sampler.workers[0].reward_model.classifier.model.state_dict()
    resumed.close()
    assert log.read_text() == (tmp_path / "whole" / "refresh.csv").read_text()  # refreshes at 150 and 300
    assert all(torch.equal(weights[k], final_weights[k]) for k in final_weights)
    strip = [{k: v for k, v in row.items() if k != "wall_s"} for row in whole.run.read_metrics()]
    assert [{k: v for k, v in row.items() if k != "wall_s"} for row in resumed.run.read_metrics()] == strip

    # a checkpoint without the refresh state (written before it was kept) cannot be resumed
    (crashed / "checkpoints" / "ckpt-000000300" / "reward-0.pt").unlink()
    (crashed / "checkpoints" / "ckpt-000000200" / "reward-0.pt").unlink()
    with pytest.raises(CheckpointError, match=r"no reward-<worker>\.pt, the refreshed image reward's state"):
        Trainer.resume(crashed, steps=400)
    with pytest.raises(CheckpointError, match=r"no reward-<worker>\.pt"):  # and so does a checkpoint given directly
        Trainer(cfg, RunDir.open(crashed), checkpoint=crashed / "checkpoints" / "ckpt-000000200")


def test_refresh_confidence_chooses_the_threshold_on_held_out_pairs_rescored_by_the_tuned_model(trained, splits):
    """``refresh_confidence``: each refresh keeps every fifth pair of its window out of the fine-tuning,
    re-scores them with the fine-tuned model, and the next window is paid with the threshold of the grid
    whose reward is closest to the state labeller's on them; the log says which threshold paid each window."""
    from types import SimpleNamespace

    import clipmotion.vision  # noqa: F401
    from clipmotion.vision.metrics import choose_min_confidence, motion_labels
    from clipmotion.vision.refresh import RefreshConfig, Refresher

    path, _, _ = trained
    _, val = splits
    reward = make_reward("motion-image", TASK, model=str(path), min_confidence=0.3, refresh_every=100,
                         refresh_steps=2, refresh_batch_size=8, refresh_confidence=True)  # fmt: skip
    refresher = reward.refresher
    o, o2 = val.pairs(np.arange(200))
    state = np.asarray(val.labels[:200])
    for start in (0, 100):  # two windows of 100 pairs, each one batch
        rows = slice(start, start + 100)
        refresher.labeller = SimpleNamespace(labels=lambda a, b, rows=rows: state[rows])  # the pairs' own labels
        batch = Transitions(obs=np.zeros((100, 39)), next_obs=np.zeros((100, 39)), frames=o[rows], next_frames=o2[rows])
        paid, tau = reward.paid_confidence, reward.classifier.model.temperature.item()
        sims = reward.similarities(batch)
        np.testing.assert_allclose(reward.rewards(batch), motion_labels(sims, tau, paid) / TASK.n, atol=1e-6)
        held = np.arange(start, start + 100) % 5 == 4
        assert len(refresher._frames) == start + 100  # the held-out fifth joined the pool after the choice
        tuned = reward.classifier.similarities(o[rows][held], o2[rows][held])  # the fine-tuned model's scores
        tau = reward.classifier.model.temperature.item()  # the fine-tuned model's
        assert refresher.min_confidence == choose_min_confidence(tuned, state[rows][held], TASK.n, tau)
        assert refresher.history[-1]["min_confidence"] == paid
    assert refresher.history[0]["min_confidence"] == 0.3  # the first window: the option's threshold
    state_dict = refresher.state_dict()
    again = make_reward("motion-image", TASK, model=str(path), min_confidence=0.3, refresh_every=100,
                        refresh_steps=2, refresh_batch_size=8, refresh_confidence=True)  # fmt: skip
    again.refresher.load_state_dict(state_dict)
    assert again.paid_confidence == reward.paid_confidence  # a resumed run pays with the chosen threshold

    zsrm_like = SimpleNamespace(kind="zsrm", task=TASK)
    with pytest.raises(ValueError, match="refresh_confidence chooses a motion model's min_confidence; a zsrm model"):
        Refresher(zsrm_like, RefreshConfig(every=10, confidence=True))
    with pytest.raises(ValueError, match="refresh_confidence must be true or false, got 'yes'"):
        RefreshConfig(every=10, confidence="yes")


def test_refresh_rehearsal_draws_a_share_of_each_batch_from_the_models_training_split(
    trained, splits, data_dir, monkeypatch
):
    """``refresh_rehearse=S``: a share S of every fine-tuning batch comes, class-balanced, from the training
    split of the dataset the model learnt from, so that a pool of agent pairs without some motion (on
    button-press: no push, no goal) cannot make the model forget it; the rest comes from the pool."""
    from types import SimpleNamespace

    import clipmotion.vision.train as vision_train
    from clipmotion.vision.refresh import RefreshConfig, rehearsal_set

    path, _, _ = trained
    train, val = splits
    options = dict(model=str(path), refresh_every=100, refresh_steps=3, refresh_batch_size=8)
    with pytest.raises(ValueError, match="the model's card does not say which dataset it was trained on"):
        make_reward("motion-image", TASK, refresh_rehearse=0.5, **options)  # this card has no data dir
    reward = make_reward("motion-image", TASK, refresh_rehearse=0.5, refresh_rehearse_data=str(data_dir), **options)
    frames, targets = reward.refresher._rehearsal
    o, o2 = train.pairs(np.arange(len(train)))  # the card's split (val_fraction 0.25), its validation episodes out
    np.testing.assert_array_equal(frames, np.stack([o, o2], axis=1))
    np.testing.assert_array_equal(targets, train.labels)

    seen, real_step = [], vision_train.train_step

    def spy(model, x, target, *args, **kwargs):
        seen.append(target.numpy())
        return real_step(model, x, target, *args, **kwargs)

    monkeypatch.setattr(vision_train, "train_step", spy)
    refresher = reward.refresher
    refresher.labeller = SimpleNamespace(labels=lambda a, b: np.zeros(100, dtype=np.int64))  # a pool of unwanted only
    w1, w2 = val.pairs(np.arange(100))
    batch = Transitions(obs=np.zeros((100, 39)), next_obs=np.zeros((100, 39)), frames=w1, next_frames=w2)
    refresher.observe(batch, reward.similarities(batch))  # one window: a refresh of 3 steps
    assert len(seen) == 3 and all(len(y) == 8 for y in seen)
    assert all((y[:4] == 0).all() for y in seen)  # half from the pool: unwanted only
    rehearsed = np.concatenate([y[4:] for y in seen])
    assert len(set(rehearsed.tolist())) > 1  # half from the training split, class-balanced: the motions too

    zsrm_like = SimpleNamespace(task=TASK, targets=lambda y: (y == TASK.n).astype(np.int64),
                                card=SimpleNamespace(training={"data": {"val_fraction": VAL, "split_seed": 0}},
                                                     render=train.render, model=SimpleNamespace(frames=1)))  # fmt: skip
    frames, targets = rehearsal_set(zsrm_like, str(data_dir))
    np.testing.assert_array_equal(frames, o2[:, None])  # ZSRM rehearses the frame o' alone
    np.testing.assert_array_equal(targets, (train.labels == TASK.n).astype(np.int64))
    with pytest.raises(FileNotFoundError, match="refresh_rehearse: dataset folder /nowhere not found"):
        rehearsal_set(zsrm_like, "/nowhere")
    with pytest.raises(ValueError, match=r"refresh_rehearse must be a share in \[0, 1\), got 1.0"):
        RefreshConfig(every=10, rehearse=1.0)
    with pytest.raises(ValueError, match="refresh_rehearse_data is only read with refresh_rehearse > 0"):
        RefreshConfig(every=10, rehearse_data="datasets/x")
    with pytest.raises(ValueError, match="is 0 rehearsed pairs and 2 pool pairs per step; each must be at least 1"):
        RefreshConfig(every=10, batch_size=2, rehearse=0.2)
    with pytest.raises(ValueError, match="is 1 rehearsed pairs and 0 pool pairs per step"):
        RefreshConfig(every=10, batch_size=1, rehearse=0.6)
    assert make_reward("motion-image", TASK, **options).refresher._rehearsal is None  # off by default


def test_refresh_options_are_checked():
    from clipmotion.vision.refresh import refresh_config

    assert refresh_config({"model": "m"}) is None
    cfg = refresh_config({"refresh_every": 500, "refresh_lr": 3e-5, "refresh_log": "r.csv"})
    assert (cfg.every, cfg.lr, cfg.log, cfg.steps) == (500, 3e-5, "r.csv", 20)
    with pytest.raises(ValueError, match=r"unknown image reward option\(s\) \['refresh_evry'\]; refresh options: "):
        refresh_config({"refresh_evry": 5})
    with pytest.raises(ValueError, match="refresh options need refresh_every"):
        refresh_config({"refresh_steps": 5})
    with pytest.raises(ValueError, match="refresh_every must be an integer >= 1, got 'often'"):
        refresh_config({"refresh_every": "often"})
    with pytest.raises(ValueError, match="refresh_lr must be a number > 0, got '3e-5'"):
        refresh_config({"refresh_every": 500, "refresh_lr": "3e-5"})  # typed values only: the CLI parses them
    with pytest.raises(ValueError, match="refresh_steps must be an integer >= 0, got -1"):
        refresh_config({"refresh_every": 10, "refresh_steps": -1})


def test_bf16_precision_trains_under_cpu_autocast_with_fp32_weights(splits, tmp_path, monkeypatch):
    train, val = splits
    with pytest.raises(ValueError, match="precision must be one of auto, fp32, bf16, got 'fp16'"):
        FinetuneConfig(precision="fp16")
    cpu = torch.device("cpu")
    assert not FinetuneConfig().autocast(cpu) and FinetuneConfig(precision="bf16").autocast(cpu)
    lines: list[str] = []
    config = FinetuneConfig(
        image_size=SIZE, epochs=3, batch_size=32, pairs_per_epoch=320, precision="bf16", device="cpu"
    )
    no_bf16_units(monkeypatch)
    with pytest.warns(RuntimeWarning, match=r"FinetuneConfig.precision='bf16' \(finetune --precision bf16\) on a CPU"):
        clf = finetune(TASK, train, val, tmp_path / "bf16.safetensors", config, progress=False, log=lines.append)
    assert any("device cpu (bf16 autocast)" in line for line in lines)
    assert clf.card.training["config"]["precision"] == "bf16"
    assert all(p.dtype == torch.float32 for p in clf.model.parameters())  # master weights stay fp32
    hist = clf.card.training["history"]
    assert hist[-1]["train_loss"] < hist[0]["train_loss"]
    # the matmuls really ran in bf16: a step's logits come out of autocast as bf16
    from clipmotion.vision.train import model_inputs, train_step

    tokens = tokenizer("small")(list(clf.card.texts))
    opt = torch.optim.SGD(clf.model.parameters(), lr=0.0)
    idx = np.arange(8)
    y = torch.from_numpy(clf.targets(train.labels[idx]))
    _, logits = train_step(clf.model.train(), model_inputs(clf.model, train, idx), y, tokens, opt, amp=True)
    assert logits.dtype == torch.bfloat16


def test_reversed_pairs_are_the_frames_backwards_with_the_state_labels_of_s_prime_s(data_dir, splits, tmp_path):
    from clipmotion.data.dataset import read_shard
    from clipmotion.rewards import MotionLabeller

    train, val = splits
    both = read_split(data_dir, TASK, "train", VAL, 0, reversed_pairs=True)
    n = len(train)
    assert len(both) == 2 * n and both.reverse.tolist() == [False] * n + [True] * n
    idx = np.arange(n)
    o, o2 = both.pairs(idx)
    r, r2 = both.pairs(idx + n)
    assert np.array_equal(r, o2) and np.array_equal(r2, o)  # the same two frames, swapped
    assert np.array_equal(both.labels[:n], train.labels) and np.array_equal(both.episodes[n:], train.episodes)
    # the reversed labels are the labeller's on (s', s), recomputed here from the shards' states
    labeller, expected = MotionLabeller(TASK), {}
    for shard in sorted(data_dir.glob("shard-*.h5")):
        data, _ = read_shard(shard)
        for i in range(len(data.length)):
            frows, _ = data.episode_slices(i)
            obs = data.observations[frows]
            expected[int(data.episode_index[i])] = labeller.labels(obs[1:], obs[:-1])
    want = np.concatenate([expected[int(e)] for e in dict.fromkeys(train.episodes.tolist())])
    assert np.array_equal(both.labels[n:], want)
    assert (both.labels[n:] != train.labels).mean() > 0.2  # played backwards, many motions change label
    # a split of the doubled set stays by episode: no episode on both sides
    a, b = both.split(0.5, seed=1)
    assert set(a.episodes.tolist()).isdisjoint(b.episodes.tolist())
    # fine-tuning on them, and the checks that config and pairs agree
    config = FinetuneConfig(image_size=SIZE, epochs=1, batch_size=32, pairs_per_epoch=64, reversed_pairs=True)
    lines: list[str] = []
    clf = finetune(TASK, both, val, tmp_path / "rev.safetensors", config, progress=False, log=lines.append)
    assert clf.card.training["config"]["reversed_pairs"] is True
    assert any(f"({n} of them reversed)" in line for line in lines)
    with pytest.raises(ValueError, match="training pairs hold none"):
        finetune(TASK, train, val, tmp_path / "x.safetensors", config, progress=False, log=lambda s: None)
    with pytest.raises(ValueError, match="held-out pairs must be forward pairs"):
        finetune(TASK, both, both, tmp_path / "x.safetensors", config, progress=False, log=lambda s: None)
    with pytest.raises(ValueError, match="reversed_pairs needs a pair model"):
        FinetuneConfig(kind="zsrm", reversed_pairs=True)


# ---------------------------------------------------------------- motion-image-progress
def _image_progress(path, **options):
    import clipmotion.vision  # noqa: F401  (registers the rewards, as the trainer does)

    return make_reward("motion-image-progress", TASK, model=str(path), **options)


def test_image_progress_observes_the_running_max_of_the_models_labels_on_rendered_frames(trained):
    """The stage the agent sees is the image model's (not the state labeller's): the running maximum
    of its labels of the episode's own frames, scored one pair per step as the agent acts."""
    from clipmotion.envs.episode import run_episode

    path, clf, _ = trained
    reward = _image_progress(path)
    assert reward.stage_dim == TASK.n + 1 and reward.needs_frames
    env = reward.observe(make_env(TASK, render=reward.render_config, episode_steps=60, seed=1))
    rng = np.random.default_rng(0)
    try:
        assert env.observation_space.shape == (TASK.obs_dim + TASK.n + 1,)
        steps = run_episode(env, lambda _o, _t: rng.uniform(-1, 1, 4).astype(np.float32), seed=1, render_fn=env.render)
    finally:
        env.close()
    frames = np.stack(steps.frames)
    labels = clf.similarities(frames[:-1], frames[1:]).argmax(1)  # the model's, batched
    raw, stage = reward.split(steps.observations)
    np.testing.assert_array_equal(stage, np.concatenate([[0], np.maximum.accumulate(labels)]))
    assert stage[-1] > 0, "the test episode should advance the stage at least once"
    batch = Transitions(steps.observations[:-1], steps.observations[1:], frames=frames[:-1], next_frames=frames[1:])
    r = reward.rewards(batch)
    goal = (labels == TASK.n) & (stage[1:] == TASK.n)
    np.testing.assert_allclose(r, np.diff(stage) + goal)
    assert r.sum() == pytest.approx(stage[-1] + goal.sum())  # each stage pays once, only goal calls per step


def test_image_progress_pays_a_loop_of_frames_nothing_more_than_staying(trained, splits):
    """Whatever the model calls the pairs of a loop (the same frames again and again), the stage
    it reached is paid once: repeating the loop k times pays the first pass's stage terms once,
    and after that only the model's goal calls at the goal stage."""
    path, clf, _ = trained
    _, val = splits
    reward = _image_progress(path, stage_value=2.0, goal_reward=0.5)
    o, o2 = val.pairs(np.arange(40))
    labels = clf.similarities(o, o2).argmax(1)
    for repeats in (1, 3):
        lab = np.tile(labels, repeats)
        stage = np.concatenate([[0], np.maximum.accumulate(lab)])
        obs = np.stack([reward.augment(np.zeros(TASK.obs_dim), int(k)) for k in stage])
        batch = Transitions(obs[:-1], obs[1:], frames=np.tile(o, (repeats, 1, 1, 1)),
                            next_frames=np.tile(o2, (repeats, 1, 1, 1)))  # fmt: skip
        r = reward.rewards(batch)
        goal_steps = int(((lab == TASK.n) & (stage[1:] == TASK.n)).sum())
        assert r.sum() == pytest.approx(2.0 * stage[-1] + 0.5 * goal_steps)
        assert stage[-1] == labels.max()  # the stage terms: the first pass's, however often it repeats
    higher, lower = (np.stack([reward.augment(np.zeros(TASK.obs_dim), k)]) for k in (1, 0))
    with pytest.raises(ValueError, match="a stage fell within a transition"):
        reward.rewards(Transitions(higher, lower, frames=o[:1], next_frames=o2[:1]))


def test_image_progress_options_and_what_it_refuses(trained, tmp_path):
    from clipmotion.agents import DDPGConfig
    from clipmotion.experiments.trainer import TrainConfig, Trainer

    path, _, _ = trained
    assert _image_progress(path, refresh_every=100).fine_tunes  # refresh_steps defaults to 20
    assert not _image_progress(path, refresh_every=100, refresh_steps=0).fine_tunes  # measures only
    with pytest.raises(ValueError, match="does not choose its threshold anew at each refresh"):
        _image_progress(path, refresh_every=100, refresh_steps=0, refresh_confidence=True)
    with pytest.raises(ValueError, match="'stage_value' must be a finite number >= 0"):
        _image_progress(path, stage_value=-1)
    with pytest.raises(ValueError, match="needs a trained image model"):
        make_reward("motion-image-progress", TASK)
    reward = _image_progress(path)
    with pytest.raises(ValueError, match="stage-augmented observations have"):
        reward.split(np.zeros((2, TASK.obs_dim)))
    cfg = TrainConfig(task=TASK.name, reward="motion-image-progress", reward_options={"model": str(path)},
                      steps=100, episode_steps=50, counterfactual_stages=True,
                      agent=DDPGConfig(hidden_dim=16, feature_dim=8))  # fmt: skip
    with pytest.raises(ValueError, match="counterfactual_stages needs a reward that tracks the task's stage from"):
        Trainer.create(cfg, tmp_path / "crm")
    assert not (tmp_path / "crm").exists()


def test_a_refreshed_image_stage_is_evaluated_with_the_samplers_fine_tuned_model(trained, tmp_path):
    """With refresh_steps > 0 the sampler fine-tunes the model whose stage the agent observes; the
    evaluator, `evaluate` and the run as an agent policy must track the stage with those weights,
    not with the checkpoint the run started from. More than one worker is refused."""
    from clipmotion.agents import DDPGConfig
    from clipmotion.experiments.agent_policy import AgentPolicy
    from clipmotion.experiments.run_dir import CheckpointError
    from clipmotion.experiments.trainer import TrainConfig, Trainer, evaluate_checkpoint

    path, _, _ = trained
    original = load_model(path, task=TASK).model.state_dict()
    options = {"model": str(path), "refresh_every": 50, "refresh_steps": 5, "refresh_batch_size": 16,
               "refresh_lr": 1e-3}  # fmt: skip
    cfg = TrainConfig(task=TASK.name, reward="motion-image-progress", reward_options=options,
                      steps=150, episode_steps=50, updates_per_episode=2, warmup_samples=50, batch_size=32,
                      eval_every=150, eval_episodes=1, eval_horizon=30, eval_early_steps=10,
                      agent=DDPGConfig(hidden_dim=16, feature_dim=8))  # fmt: skip
    with pytest.raises(ValueError, match="with 2 workers each would fine-tune its own: use workers=1"):
        Trainer.create(TrainConfig.from_dict({**cfg.to_dict(), "workers": 2}), tmp_path / "two")
    assert not (tmp_path / "two").exists()
    trainer = Trainer.create(cfg, tmp_path / "run")
    try:
        assert trainer.syncs_stage_model
        rows = trainer.train()
        tuned = trainer.sampler.workers[0].reward_model.model_state()
        evaluated = trainer.reward_model.model_state()  # the evaluator's stage model
    finally:
        trainer.close()
    assert any(not torch.equal(tuned[k], original[k]) for k in original)  # the sampler fine-tuned it
    assert all(torch.equal(evaluated[k], tuned[k]) for k in tuned)  # and the evaluator scored with that
    again = evaluate_checkpoint(tmp_path / "run")
    assert again["success_rate"] == rows[-1]["success_rate"]
    assert again["env_return"] == pytest.approx(rows[-1]["env_return"])
    policy = AgentPolicy(tmp_path / "run", TASK)
    held = policy._image.model_state()
    assert all(torch.equal(held[k], tuned[k]) for k in tuned)
    (tmp_path / "run" / "checkpoints" / "ckpt-000000150" / "reward-0.pt").unlink()
    with pytest.raises(CheckpointError, match=r"reward-0\.pt: missing"):
        evaluate_checkpoint(tmp_path / "run")


def test_a_refreshed_image_stage_trains_on_ray_as_in_process(trained, tmp_path):
    """The Ray backend runs the same Worker in an actor process: its fine-tuned stage model must reach
    the evaluator (``RaySampler.get_reward_model_state``) and the checkpoint as the in-process one does,
    and the two backends train alike."""
    ray = pytest.importorskip("ray")
    from clipmotion.agents import DDPGConfig
    from clipmotion.experiments.trainer import TrainConfig, Trainer, evaluate_checkpoint
    from test_train_loop import rows_without_time

    path, _, _ = trained
    original = load_model(path, task=TASK).model.state_dict()
    options = {"model": str(path), "refresh_every": 50, "refresh_steps": 5, "refresh_batch_size": 16,
               "refresh_lr": 1e-3}  # fmt: skip
    results = {}
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        for backend in ("ray", "inprocess"):
            cfg = TrainConfig(task=TASK.name, reward="motion-image-progress", reward_options=options, backend=backend,
                              steps=150, episode_steps=50, updates_per_episode=2, warmup_samples=50, batch_size=32,
                              eval_every=150, eval_episodes=1, eval_horizon=30, eval_early_steps=10, torch_threads=1,
                              agent=DDPGConfig(hidden_dim=16, feature_dim=8))  # fmt: skip
            trainer = Trainer.create(cfg, tmp_path / backend)
            try:
                assert trainer.syncs_stage_model
                rows = trainer.train()
                tuned = trainer.sampler.get_reward_model_state()  # from the Ray actor, for "ray"
                evaluated = trainer.reward_model.model_state()
                results[backend] = rows, tuned, trainer.buffer.reward[: trainer.samples].copy()
            finally:
                trainer.close()
            assert any(not torch.equal(tuned[k], original[k]) for k in original)  # the worker fine-tuned it
            assert all(torch.equal(evaluated[k], tuned[k]) for k in tuned)  # and the evaluator scored with that
            again = evaluate_checkpoint(tmp_path / backend)
            assert again["success_rate"] == rows[-1]["success_rate"]
            assert again["env_return"] == pytest.approx(rows[-1]["env_return"])
    finally:
        ray.shutdown()
    (ray_rows, ray_tuned, ray_rewards), (local_rows, local_tuned, local_rewards) = results["ray"], results["inprocess"]
    assert len(ray_rewards) == len(local_rewards) == 150
    np.testing.assert_allclose(ray_rewards, local_rewards, rtol=1e-5, atol=1e-6)
    for k in local_tuned:
        torch.testing.assert_close(ray_tuned[k], local_tuned[k])
    assert [r["samples"] for r in ray_rows] == [r["samples"] for r in local_rows] == [0, 150]
    for ray_row, local_row in zip(rows_without_time(ray_rows), rows_without_time(local_rows), strict=True):
        assert ray_row.keys() == local_row.keys()
        for key, value in local_row.items():
            assert ray_row[key] == (pytest.approx(value) if isinstance(value, float) else value), key


def test_image_progress_trains_evaluates_and_resumes_with_the_models_stage(trained, tmp_path):
    """A tiny run: the agent observes the image stage in training and in evaluation, the buffer keeps
    it, `evaluate` re-runs a checkpoint with the model's stage, and so does the run as an agent policy."""
    from clipmotion.agents import DDPGConfig
    from clipmotion.experiments.agent_policy import AgentPolicy
    from clipmotion.experiments.trainer import TrainConfig, Trainer, evaluate_checkpoint

    path, _, _ = trained
    options = {"model": str(path), "refresh_every": 100, "refresh_steps": 0}  # measured, never tuned
    cfg = TrainConfig(task=TASK.name, reward="motion-image-progress", reward_options=options,
                      steps=200, episode_steps=50, updates_per_episode=2, warmup_samples=100, batch_size=32,
                      eval_every=100, eval_episodes=1, eval_horizon=30, eval_early_steps=10,
                      agent=DDPGConfig(hidden_dim=16, feature_dim=8))  # fmt: skip
    trainer = Trainer.create(cfg, tmp_path / "run")
    try:
        worker = trainer.sampler.workers[0]
        assert worker.env.observation_space.shape == (TASK.obs_dim + TASK.n + 1,)
        assert type(trainer.evaluator.env).__name__ == "ImageStageObservation"
        rows = trainer.train()
        stored = trainer.buffer.obs[: trainer.samples]
        stage = stored[:, TASK.obs_dim :]
        assert np.all(stage.sum(1) == 1)  # a one-hot in every stored observation
    finally:
        trainer.close()
    assert [r["samples"] for r in rows] == [0, 100, 200]
    log = (tmp_path / "run" / "refresh.csv").read_text().splitlines()
    assert len(log) == 1 + 2  # the agent's transitions, labelled by the state labeller on the raw states
    again = evaluate_checkpoint(tmp_path / "run")
    assert again["samples"] == 200 and again["success_rate"] == rows[-1]["success_rate"]
    assert again["env_return"] == pytest.approx(rows[-1]["env_return"])
    # as a policy (label --policy, collect agent:RUN_DIR) it acts on its image model's stage, as in evaluation
    from clipmotion.agents import DDPGAgent
    from clipmotion.data.labelling import VARIATIONS_SEED, label_episodes
    from clipmotion.envs.episode import run_episode
    from clipmotion.experiments.run_dir import load_checkpoint

    (run,) = label_episodes(TASK, f"agent:{tmp_path / 'run'}", episodes=1, seed=4, episode_steps=30)
    assert run.episode.observations.shape == (31, TASK.obs_dim)  # the raw states, labelled by the state labeller
    reward = _image_progress(path)
    agent_state, _ = load_checkpoint(tmp_path / "run" / "checkpoints" / "ckpt-000000200")
    agent = DDPGAgent(TASK.obs_dim + TASK.n + 1, 4, cfg.agent, seed=cfg.seed)
    agent.load_state_dict(agent_state)
    env = reward.observe(make_env(TASK, episode_steps=30, render=reward.render_config, seed=VARIATIONS_SEED))
    try:
        steps = run_episode(env, lambda o, _t: agent.act(o, 200, eval_mode=True), seed=4)
    finally:
        env.close()
    raw, stage = reward.split(steps.observations)
    assert stage.max() > 0, "the test episode should advance the image stage"
    np.testing.assert_allclose(run.episode.observations, raw, atol=1e-6)  # the same actions, step by step
    # and in a dataset (collect's agent:RUN_DIR), whose frames must be the model's
    from clipmotion.data.collect import CollectConfig, ShardCollector

    r = reward.render_config
    mix = f"agent:{tmp_path / 'run'}=1"
    collector = ShardCollector(CollectConfig(task=TASK.name, samples=20, episode_steps=20, image_size=r.size,
                                             camera=r.camera, policy_mix=mix))  # fmt: skip
    try:
        record = collector.episode(0)
    finally:
        collector.close()
    assert record.observations.shape == (21, TASK.obs_dim) and record.frames.shape == (21, r.size, r.size, 3)
    collector = ShardCollector(CollectConfig(task=TASK.name, samples=20, episode_steps=20, image_size=r.size + 8,
                                             camera=r.camera, policy_mix=mix))  # fmt: skip
    try:
        with pytest.raises(ValueError, match=f"tracks from {r.size} px frames"):
            collector.episode(0)
    finally:
        collector.close()
    policy = AgentPolicy(tmp_path / "run", TASK)
    assert policy.render_config == reward.render_config
    with pytest.raises(RuntimeError, match=r"act in the env that policy.observe\(env\) returns"):
        policy.act(np.zeros(TASK.obs_dim))
    with pytest.raises(ValueError, match="this env renders None"):
        policy.observe(make_env(TASK, episode_steps=30))
    # what results/image-100k/stage-fractions.py writes for such a run (2 short episodes here)
    import importlib.util
    from pathlib import Path

    script = Path(__file__).parents[1] / "results" / "image-100k" / "stage-fractions.py"
    spec = importlib.util.spec_from_file_location("stage_fractions", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.EPISODES, module.STEPS = 2, 30
    line = module.row(tmp_path / "run")
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[0].endswith("run") and cells[1] == "200" and cells[2] == "any"  # the run's advance rule
    assert cells[3] in ("0%", "50%", "100%")
    same, ahead, behind = (float(v) for v in cells[5].split(" / "))
    assert same + ahead + behind == pytest.approx(1.0, abs=0.015)
    assert "unwanted" in cells[4] or "reach" in cells[4]
    assert cells[6] == "—"  # no image potential in this run
    values = np.array([[0.0, 0.5], [0.1, 0.5], [0.3, 0.6], [0.3, 0.9]])  # 4 frames, 2 stages
    # stage after each step: 0, then 1 (the step that moves it is not within a stage), then 1
    np.testing.assert_allclose(module.within_stage_steps(values, np.array([0, 1, 1])), [0.1, 0.3])


def test_image_progress_in_the_gym_wrapper_pays_its_stage_and_labels_the_raw_state(trained):
    path, clf, _ = trained
    reward = _image_progress(path)
    env = MotionReward(make_env(TASK, render=reward.render_config, seed=2), reward=reward)
    rng = np.random.default_rng(1)
    try:
        obs, info = env.reset(seed=2)
        assert obs.shape == (TASK.obs_dim + TASK.n + 1,) and info["stage"] == 0
        prev, stage = env.render(), 0
        for _ in range(8):
            obs, r, _, _, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
            frame = env.render()
            label = int(clf.similarities(prev[None], frame[None]).argmax(1)[0])
            new = max(stage, label)
            assert info["stage"] == new == int(np.argmax(obs[TASK.obs_dim :]))
            assert r == pytest.approx((new - stage) + float(label == TASK.n and new == TASK.n))
            assert 0 <= info["motion"] <= TASK.n  # the state labeller's, on the raw state
            prev, stage = frame, new
    finally:
        env.close()


# ---------------------------------------------------------------- the one-frame image potential
def test_potential_targets_are_motion_progress_psi_at_every_stage(data_dir):
    """Column ``k`` of the targets is motion-progress's ψ_k of the frame's state, so at the stage the
    state labeller tracked along each episode, ``k + target`` is that reward's own potential Φ(s, k)."""
    from clipmotion.rewards import ProgressReward
    from clipmotion.vision.potential import potential_targets, read_frames

    data = read_frames(data_dir, TASK, "all")
    targets = potential_targets(TASK, data.states)
    assert targets.shape == (len(data), TASK.n + 1) and targets.min() >= 0.0 and targets.max() <= 1.0
    progress = ProgressReward(TASK)
    phi = progress.potential(progress.tracker.augment(data.states, data.stages))
    np.testing.assert_allclose(data.stages + targets[np.arange(len(data)), data.stages], phi, atol=1e-6)
    assert len(np.unique(data.stages)) > 1, "the test episodes should reach more than one stage"
    assert not np.allclose(targets[:, 0], targets[:, -1]), "reaching and the goal close different distances"
    with pytest.raises(ValueError, match="unknown option"):
        potential_targets(TASK, data.states, {"goal_reward": 2})


@pytest.fixture(scope="module")
def potential(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("potential") / "psi.safetensors"
    code = main(["train-potential", "--task", TASK.name, "--data", str(data_dir), "--heldout", str(data_dir),
                 "--out", str(out), "--image-size", str(SIZE), "--epochs", "4", "--batch-size", "32",
                 "--val-fraction", str(VAL), "--threads", "1", "--no-progress"])  # fmt: skip
    assert code == 0
    return out


def test_train_potential_learns_psi_from_frames_and_its_checkpoint_round_trips(potential, data_dir, capsys):
    from clipmotion.vision.potential import load_potential, metrics_path, potential_targets, read_frames

    metrics = json.loads(metrics_path(potential).read_text())
    val = read_frames(data_dir, TASK, "val", VAL, 0)
    train = read_frames(data_dir, TASK, "train", VAL, 0)
    psi = potential_targets(TASK, val.states)
    mean_guess = np.abs(psi - potential_targets(TASK, train.states).mean(0)).mean()  # the best constant, roughly
    assert metrics["val"]["frames"] == len(val) and metrics["val"]["mae"] < mean_guess
    assert metrics["pretrained"] == "RANDOMLY INITIALISED (no pretrained weights)"
    assert metrics["heldout"]["frames"] == len(read_frames(data_dir, TASK, "all"))
    model, card = load_potential(potential, TASK)
    assert card.kind == "potential" and card.training["frames"] == len(train)
    pred = model.predict(val.frames)
    assert pred.shape == (len(val), TASK.n + 1)
    np.testing.assert_allclose(np.abs(pred - psi).mean(), metrics["val"]["mae"], rtol=1e-5)
    with pytest.raises(ValueError, match="image potential"):
        load_model(potential)  # not a classifier
    with pytest.raises(ValueError, match="trained for task"):
        load_potential(potential, load_task("pick-place-v3"))
    with pytest.raises(ValueError, match="must have shape"):
        model.predict(np.zeros((2, SIZE + 1, SIZE + 1, 3), dtype=np.uint8))
    assert main(["train-potential", "--task", TASK.name, "--data", str(data_dir), "--out", str(potential) + "x",
                 "--target-option", "scale"]) == 2  # fmt: skip
    assert "KEY=VALUE" in capsys.readouterr().err


def test_image_progress_with_a_potential_pays_its_frames_potential_and_a_loop_nothing(trained, potential, splits):
    """``r = w·(k' + ψ̂_k'(o') − k − ψ̂_k(o)) + g·goal``: along frames that come back to where they
    began at one stage, everything but the goal calls sums to zero."""
    from clipmotion.vision.potential import load_potential

    path, clf, _ = trained
    _, val = splits
    with pytest.raises(ValueError, match="not an image potential"):
        _image_progress(path, potential=str(path))
    reward = _image_progress(path, potential=str(potential), stage_value=2.0, goal_reward=0.5)
    assert "potential" in reward.describe() and "RANDOMLY INITIALISED" in reward.describe()
    psi_model, _ = load_potential(potential, TASK)
    o, o2 = val.pairs(np.arange(30))
    labels = clf.similarities(o, o2).argmax(1)
    stage = np.concatenate([[0], np.maximum.accumulate(labels)])
    obs = np.stack([reward.augment(np.zeros(TASK.obs_dim), int(k)) for k in stage])
    r = reward.rewards(Transitions(obs[:-1], obs[1:], frames=o, next_frames=o2))
    rows = np.arange(len(o))
    psi, psi2 = psi_model.predict(o)[rows, stage[:-1]], psi_model.predict(o2)[rows, stage[1:]]
    goal = (labels == TASK.n) & (stage[1:] == TASK.n)
    np.testing.assert_allclose(r, 2.0 * (np.diff(stage) + psi2 - psi) + 0.5 * goal, atol=1e-5)
    assert np.abs(psi2 - psi).max() > 0, "the potential should tell some of these frames apart"
    # consecutive pairs (each o the o' before it) are scored once per frame; shuffled, pair by pair
    assert np.array_equal(o[1:], o2[:-1]), "the pairs above should be one episode's consecutive steps"
    perm = np.random.default_rng(0).permutation(len(o))
    shuffled = reward.rewards(Transitions(obs[:-1][perm], obs[1:][perm], frames=o[perm], next_frames=o2[perm]))
    np.testing.assert_allclose(shuffled, r[perm], atol=1e-5)
    # a loop: frames f_0 .. f_m, f_0 again, all at one stage
    loop = np.concatenate([o[:10], o[:1]])
    k = int(stage[-1])
    aug = np.stack([reward.augment(np.zeros(TASK.obs_dim), k)] * len(loop))
    lr = reward.rewards(Transitions(aug[:-1], aug[1:], frames=loop[:-1], next_frames=loop[1:]))
    goal_calls = (clf.similarities(loop[:-1], loop[1:]).argmax(1) == TASK.n) & (k == TASK.n)
    assert lr.sum() == pytest.approx(0.5 * goal_calls.sum(), abs=1e-4)


def _random_tracked_episode(reward, steps: int, seed: int, action_seed: int):
    """One episode of uniform random actions through ``reward``'s image stage tracker (rendered)."""
    from clipmotion.envs.episode import run_episode

    env = reward.observe(make_env(TASK, render=reward.render_config, episode_steps=steps, seed=seed))
    rng = np.random.default_rng(action_seed)
    try:
        act = lambda _o, _t: rng.uniform(-1, 1, 4).astype(np.float32)  # noqa: E731
        return run_episode(env, act, seed=seed, render_fn=env.render)
    finally:
        env.close()


def test_image_progress_advance_next_moves_one_stage_at_a_time_on_rendered_frames(trained):
    """``advance="next"``: a label further ahead than the next stage leaves the stage where it is."""

    path, clf, _ = trained
    with pytest.raises(ValueError, match="'advance' must be one of any, next"):
        _image_progress(path, advance="max")
    reward = _image_progress(path, advance="next")
    assert [reward.next_stage(1, label) for label in (0, 1, 2, 3, 4)] == [1, 1, 2, 1, 1]
    steps = _random_tracked_episode(reward, steps=60, seed=1, action_seed=0)
    frames = np.stack(steps.frames)
    labels = clf.similarities(frames[:-1], frames[1:]).argmax(1)
    expected = [0]
    for label in labels:
        expected.append(expected[-1] + 1 if label == expected[-1] + 1 else expected[-1])
    _, stage = reward.split(steps.observations)
    np.testing.assert_array_equal(stage, expected)
    assert np.all(np.diff(stage) <= 1)


def test_confirm_stage_moves_only_on_the_m_th_proposal_in_a_row():
    """``confirm_stage``: a proposal that is not the m-th in a row moves nothing, a pair without one
    resets the count, a move taken restarts it; m = 1 takes every move."""
    from clipmotion.vision.progress import confirm_stage

    def replay(proposals_ahead, m):  # 1 where the rule proposes the next stage, 0 where it does not
        stage, streak, out = 0, 0, []
        for ahead in proposals_ahead:
            stage, streak = confirm_stage(stage, stage + ahead, streak, m)
            out.append(stage)
        return out

    calls = [1, 0, 1, 1, 1, 0, 1, 1, 1, 1]
    assert replay(calls, 1) == [1, 1, 2, 3, 4, 4, 5, 6, 7, 8]
    assert replay(calls, 2) == [0, 0, 0, 1, 1, 1, 1, 2, 2, 3]
    assert replay(calls, 3) == [0, 0, 0, 0, 1, 1, 1, 1, 2, 2]
    assert confirm_stage(2, 2, 4, 5) == (2, 0) and confirm_stage(2, 1, 4, 5) == (2, 0)


def test_image_progress_confirm_moves_the_stage_after_m_calls_in_a_row_on_rendered_frames(trained):
    """``confirm=m``: the tracked stage of a rendered random episode is the ``advance="next"`` rule taken
    on every m-th pair in a row that it would move (replayed by hand from the model's labels); m = 1 is
    the plain rule, and a count that is not a whole number >= 1 is refused."""
    path, clf, _ = trained
    for bad in (0, 2.5, True, "3"):
        with pytest.raises(ValueError, match="'confirm' must be a whole number >= 1"):
            _image_progress(path, advance="next", confirm=bad)

    def run(m):
        reward = _image_progress(path, advance="next", confirm=m)
        steps = _random_tracked_episode(reward, steps=60, seed=1, action_seed=0)
        return np.stack(steps.frames), reward.split(steps.observations)[1]

    frames, plain = run(1)
    labels = clf.similarities(frames[:-1], frames[1:]).argmax(1)
    for m in (2, 3):
        frames_m, stage = run(m)
        np.testing.assert_array_equal(frames_m, frames)  # random actions: the same states whatever the stage
        expected, streak = [0], 0
        for label in labels:
            k = expected[-1]
            streak = streak + 1 if label == k + 1 else 0
            if streak >= m:
                k, streak = k + 1, 0
            expected.append(k)
        np.testing.assert_array_equal(stage, expected)
        assert stage.max() <= plain.max()
    assert plain.max() >= 1, "the random episode should leave stage 0 under the plain rule"


def test_image_progress_reuses_the_stage_trackers_scores_for_its_episode_batch(trained, monkeypatch):
    """The sampler's batch right after an episode is scored by the stage tracker already: the reward
    reuses those similarities (no second pass of the model) and pays what a fresh scoring pays."""

    path, _, _ = trained
    reward, fresh = _image_progress(path), _image_progress(path)
    steps = _random_tracked_episode(reward, steps=40, seed=2, action_seed=1)
    frames, obs = np.stack(steps.frames), steps.observations
    batch = Transitions(obs[:-1], obs[1:], frames=frames[:-1], next_frames=frames[1:])
    expected = fresh.rewards(batch)
    calls = []
    monkeypatch.setattr(reward, "similarities", lambda b: calls.append(len(b.obs)) or fresh.similarities(b))
    np.testing.assert_allclose(reward.rewards(batch), expected, atol=1e-6)
    assert calls == [], "the episode's own pairs should not be scored again"
    # any other batch (here the first 10 of those pairs) is scored as it comes
    part = Transitions(obs[:-1][:10], obs[1:][:10], frames=frames[:-1][:10], next_frames=frames[1:][:10])
    np.testing.assert_allclose(reward.rewards(part), fresh.rewards(part), atol=1e-6)
    assert calls == [10]


def test_potential_loss_step_term_charges_neighbours_wrong_by_different_amounts():
    """With ``pair_weight`` λ the loss adds λ · mean((Δψ̂ − Δψ)² / E[Δψ²]) over the pairs: an error
    shared by both frames of a pair costs the frame term only, one that flips between them costs more."""
    from clipmotion.vision.potential import PotentialConfig, potential_loss

    y = torch.tensor([[0.2, 0.5], [0.3, 0.1], [0.25, 0.5], [0.3, 0.3]])  # pairs (0, 2) and (1, 3)
    shared = y + 0.1  # both frames of a pair 0.1 too high: the steps are right
    assert potential_loss(shared, y, 0.0).item() == pytest.approx(0.01)
    assert potential_loss(shared, y, 5.0).item() == pytest.approx(0.01)
    flipped = y + torch.tensor([[0.1], [0.1], [-0.1], [-0.1]])  # each step 0.2 too low, the frames as far off
    scale = torch.tensor([0.5, 2.0])
    assert potential_loss(flipped, y, 0.0).item() == pytest.approx(0.01)
    expected = 0.01 + 3.0 * (0.04 / scale).mean().item()
    assert potential_loss(flipped, y, 3.0, scale).item() == pytest.approx(expected)
    with pytest.raises(ValueError, match="even number of rows"):
        potential_loss(flipped[:3], y[:3], 1.0)
    for bad in (-1.0, float("nan"), True):
        with pytest.raises(ValueError, match="pair_weight must be a number >= 0"):
            PotentialConfig(pair_weight=bad)
    with pytest.raises(ValueError, match="needs batch_size >= 2"):
        PotentialConfig(pair_weight=1.0, batch_size=1)


def test_train_potential_with_a_step_term_fits_the_steps_better(potential, data_dir, tmp_path):
    """``--pair-weight``: the same training with the step term; the card records λ, and the
    within-stage shaping reward (the ψ̂ differences) is closer to the state's than without it."""
    from clipmotion.vision.potential import load_potential, metrics_path

    out = tmp_path / "psi-pairs.safetensors"
    code = main(["train-potential", "--task", TASK.name, "--data", str(data_dir), "--heldout", str(data_dir),
                 "--out", str(out), "--image-size", str(SIZE), "--epochs", "4", "--batch-size", "32",
                 "--val-fraction", str(VAL), "--threads", "1", "--no-progress", "--pair-weight", "1"])  # fmt: skip
    assert code == 0
    _, card = load_potential(out, TASK)
    assert card.training["config"]["pair_weight"] == 1.0
    plain, pairs = (json.loads(metrics_path(p).read_text())["heldout"]["within"] for p in (potential, out))
    assert pairs["transitions"] == plain["transitions"] > 0
    assert pairs["mae"] < plain["mae"]


def test_train_potential_writes_the_stage_gate_where_real_motions_begin(potential, data_dir):
    """``gate.thresholds[k]``: the 5% quantile of ψ̂_k(o') over the pairs where the state labeller first
    calls motion k + 1 in each training episode — computed here by hand from the frames."""
    from clipmotion.vision.potential import describe_metrics, gate_thresholds, load_potential, metrics_path, read_frames

    metrics = json.loads(metrics_path(potential).read_text())
    gate = metrics["gate"]
    assert json.dumps(gate["thresholds"], separators=(",", ":")) in describe_metrics(metrics)
    model, _ = load_potential(potential, TASK)
    train = read_frames(data_dir, TASK, "train", VAL, 0)
    pred, labeller = model.predict(train.frames), MotionLabeller(TASK)
    firsts = [[] for _ in range(TASK.n)]
    for e in np.unique(train.episodes):
        rows = np.flatnonzero(train.episodes == e)
        labels = labeller.labels(train.states[rows[:-1]], train.states[rows[1:]])
        for k in range(TASK.n):
            if (labels == k + 1).any():
                firsts[k].append(pred[rows[np.argmax(labels == k + 1) + 1], k])
    assert gate["quantile"] == 0.05 and gate["counts"] == [len(v) for v in firsts]
    assert sum(gate["counts"]) > 0, "the collected episodes should show some motions"
    expected = [np.quantile(v, 0.05) if v else 0.0 for v in firsts]
    np.testing.assert_allclose(gate["thresholds"], expected, atol=1e-4)
    with pytest.raises(ValueError, match=r"quantile must be in \[0, 1\)"):
        gate_thresholds(model, train, TASK, quantile=1.0)


def test_image_progress_gate_moves_the_stage_only_where_the_potential_agrees(trained, potential):
    """``gate=[τ_0..τ_{n-1}]``: the stage leaves k only on a pair labelled k + 1 whose second frame has
    ψ̂_k ≥ τ_k (replayed by hand over a rendered random episode), and the goal pays only where
    ψ̂_n(o') ≥ τ_{n-1}; a gate of zeros is the plain ``advance="next"`` rule."""
    from clipmotion.vision.potential import load_potential

    path, clf, _ = trained
    with pytest.raises(ValueError, match="needs potential=CKPT and advance='next'"):
        _image_progress(path, gate=[0.0] * TASK.n, advance="next")
    with pytest.raises(ValueError, match="needs potential=CKPT and advance='next'"):
        _image_progress(path, gate=[0.0] * TASK.n, potential=str(potential))
    with pytest.raises(ValueError, match=f"list of {TASK.n} thresholds in"):
        _image_progress(path, gate=[0.5], potential=str(potential), advance="next")
    with pytest.raises(ValueError, match=f"list of {TASK.n} thresholds in"):
        _image_progress(path, gate=[0.5, 0.5, 2.0, 0.5], potential=str(potential), advance="next")
    psi_model, _ = load_potential(potential, TASK)

    def run(gate):
        reward = _image_progress(path, potential=str(potential), advance="next", gate=gate)
        assert ("stage gate" in reward.describe()) == (gate is not None)
        steps = _random_tracked_episode(reward, steps=60, seed=1, action_seed=0)
        return reward, np.stack(steps.frames), reward.split(steps.observations)[1]

    plain, frames, plain_stage = run(None)
    labels = clf.similarities(frames[:-1], frames[1:]).argmax(1)
    psi = psi_model.predict(frames)
    zero, _, zero_stage = run([0.0] * TASK.n)
    np.testing.assert_array_equal(zero_stage, plain_stage)
    assert plain_stage.max() >= 1, "the random episode should leave stage 0 under the plain rule"
    # a gate just above ψ̂ at the first advance: that advance (and all after it) waits for a higher ψ̂
    first = int(np.argmax(np.diff(plain_stage) > 0))
    gate = [0.0] * TASK.n
    gate[0] = min(1.0, float(psi[first + 1, 0]) + 1e-3)
    reward, _, stage = run(gate)
    expected = [0]
    for t, label in enumerate(labels):
        k = expected[-1]
        expected.append(k + 1 if label == k + 1 and psi[t + 1, k] >= gate[k] else k)
    np.testing.assert_array_equal(stage, expected)
    assert stage[first + 1] == 0, "the gated stage should not advance where the plain one did"
    # the goal pay: at the goal stage, a goal call pays only where ψ̂_n(o') ≥ τ_{n-1}
    n = TASK.n
    obs = np.stack([reward.augment(np.zeros(TASK.obs_dim), n)] * len(frames))
    batch = Transitions(obs[:-1], obs[1:], frames=frames[:-1], next_frames=frames[1:])
    shaping = psi[1:, n] - psi[:-1, n]
    for tau in (0.0, float(np.median(psi[1:, n])), 1.0):
        gated = _image_progress(path, potential=str(potential), advance="next", gate=[0.0] * (n - 1) + [tau])
        gated._labels = lambda sims: np.full(len(sims), n)  # the model calls every pair goal
        r = gated.rewards(batch)
        paid = psi[1:, n] >= tau
        np.testing.assert_allclose(r, shaping + paid, atol=1e-5)
        assert 0 < paid.sum() < len(paid) or tau in (0.0, 1.0)
    assert zero.gate == [0.0] * n


# ---------------------------------------------------------------- on-policy refresh of the potential
def _episode_batches(reward, data_dir, split: str = "val"):
    """Each episode of ``data_dir``'s ``split`` as the sampler's batch: consecutive pairs with their real
    states (the stage the state labeller tracked appended, as the agent would observe an image stage)."""
    from clipmotion.vision.potential import read_frames

    data = read_frames(data_dir, TASK, split, VAL, 0)
    batches = []
    for e in np.unique(data.episodes):
        rows = np.flatnonzero(data.episodes == e)
        aug = np.stack([reward.augment(data.states[r], int(data.stages[r])) for r in rows])
        batches.append(Transitions(aug[:-1], aug[1:], frames=data.frames[rows[:-1]], next_frames=data.frames[rows[1:]]))
    return batches


def test_potential_refresh_measures_psi_on_the_agents_frames_then_fine_tunes_it(trained, potential, data_dir):
    """``potential_refresh_steps``: every ``refresh_every`` samples ψ̂ is measured on the window's frames
    against their states' ψ (before tuning), the window joins the pool, and ψ̂ is fine-tuned on it; the
    batch that triggers a refresh keeps the rewards of the ψ̂ that scored it. Measured again on the same
    frames, the tuned ψ̂ is closer to ψ. ``steps=0`` measures and leaves ψ̂ alone."""
    from clipmotion.vision.potential import load_potential, potential_targets
    from clipmotion.vision.potential_refresh import POTENTIAL_REFRESH_FIELDS

    path, _, _ = trained
    original, _ = load_potential(potential, TASK)
    options = dict(potential=str(potential), refresh_every=1, refresh_steps=0)
    plain = _image_progress(path, **options)
    probe = _image_progress(path, **options, potential_refresh_steps=0)
    batches = _episode_batches(plain, data_dir)
    every = sum(len(b.obs) for b in batches)  # one refresh per pass over the episodes
    log = data_dir.parent / "psi-refresh.csv"
    tuned = _image_progress(path, potential=str(potential), refresh_every=every, refresh_steps=0,
                            potential_refresh_steps=30, potential_refresh_batch_size=16, potential_refresh_lr=1e-4,
                            potential_refresh_log=str(log))  # fmt: skip
    assert tuned.fine_tunes and not plain.fine_tunes and not probe.fine_tunes
    for b in batches:  # the first pass: paid by the untouched ψ̂, the refresh comes with the last batch
        np.testing.assert_allclose(tuned.rewards(b), plain.rewards(b), atol=1e-6)
    (first,) = tuned.potential_refresher.history
    assert first["samples"] == first["pairs"] == first["pool"] == every and np.isfinite(first["loss"])
    frames = np.concatenate([f for b in batches for f in (b.frames, b.next_frames)])  # both frames of each pair
    states = np.concatenate([tuned.split(s)[0] for b in batches for s in (b.obs, b.next_obs)])
    psi = potential_targets(TASK, states)
    assert first["psi_mae"] == pytest.approx(np.abs(original.predict(frames) - psi).mean(), rel=1e-4)
    changed = tuned.potential.state_dict()
    assert any(not torch.equal(changed[k], v) for k, v in original.state_dict().items())
    assert not np.allclose(tuned.rewards(batches[0]), plain.rewards(batches[0]), atol=1e-6)  # tuned from here on
    for b in batches[1:]:
        tuned.rewards(b)
    second = tuned.potential_refresher.history[1]  # the same frames again, measured before the second tuning
    assert second["psi_mae"] < first["psi_mae"], (second, first)
    assert second["pool"] == 2 * every
    assert log.read_text().splitlines()[0].split(",") == list(POTENTIAL_REFRESH_FIELDS)
    assert len(log.read_text().splitlines()) == 1 + 2
    assert first["within_pairs"] > 0 and -1 <= first["within_corr"] <= 1

    for b in batches:  # measure only: a row per window, ψ̂ as it was, nothing kept in a pool
        probe.rewards(b)
    assert len(probe.potential_refresher.history) == len(batches) and probe.potential_refresher._frames == []
    assert all(torch.equal(probe.potential.state_dict()[k], v) for k, v in original.state_dict().items())

    # the refresh state: another copy of the reward takes it and pays as the tuned one does
    state = tuned.refresh_state()
    again = _image_progress(path, potential=str(potential), refresh_every=every, refresh_steps=0,
                            potential_refresh_steps=30, potential_refresh_batch_size=16, potential_refresh_lr=1e-4,
                            potential_refresh_log=str(log))  # fmt: skip
    again.load_refresh_state(state)
    np.testing.assert_allclose(again.rewards(batches[0]), tuned.rewards(batches[0]), atol=1e-6)
    assert again.potential_refresher.history == tuned.potential_refresher.history
    evaluator = _image_progress(path, potential=str(potential), refresh_every=every, refresh_steps=0,
                                potential_refresh_steps=30)  # fmt: skip
    evaluator.load_refreshed_weights(state)  # what `evaluate` does with a checkpoint's reward-0.pt
    np.testing.assert_allclose(evaluator.rewards(batches[1]), tuned.rewards(batches[1]), atol=1e-6)
    with pytest.raises(ValueError, match="has no potential refresh, the checkpointed refresh state a"):
        plain.load_refresh_state(state)


def test_potential_refresh_options_are_checked(trained, potential):
    path, _, _ = trained
    with pytest.raises(ValueError, match="give refresh_every=K as well"):
        _image_progress(path, potential=str(potential), potential_refresh_steps=5)
    with pytest.raises(ValueError, match=r"fine-tune ψ̂: give potential=CKPT"):
        _image_progress(path, refresh_every=10, potential_refresh_steps=5)
    with pytest.raises(ValueError, match=r"unknown image reward option\(s\) \['potential_refresh_every'\]"):
        _image_progress(path, potential=str(potential), refresh_every=10, potential_refresh_every=5)
    with pytest.raises(ValueError, match="potential_refresh_lr must be a number > 0"):
        _image_progress(path, potential=str(potential), refresh_every=10, potential_refresh_lr=0)
    with pytest.raises(ValueError, match="potential_refresh_steps must be an integer >= 0"):
        _image_progress(path, potential=str(potential), refresh_every=10, potential_refresh_steps=-1)


def test_a_run_with_potential_refresh_evaluates_and_resumes_with_the_tuned_psi(trained, potential, tmp_path):
    """In a training run the sampler's reward tunes ψ̂; the evaluator's stage model (whose gate reads ψ̂)
    and `evaluate` take the tuned ψ̂, the run writes potential-refresh.csv, and a run killed after its
    checkpoint resumes into the run that was never stopped."""
    import shutil

    from clipmotion.agents import DDPGConfig
    from clipmotion.experiments.trainer import TrainConfig, Trainer, evaluate_checkpoint
    from clipmotion.vision.potential import load_potential

    path, _, _ = trained
    original = load_potential(potential, TASK)[0].state_dict()
    options = {"model": str(path), "potential": str(potential), "advance": "next", "gate": [0.0] * TASK.n,
               "refresh_every": 50, "refresh_steps": 0, "potential_refresh_steps": 3,
               "potential_refresh_batch_size": 8, "potential_refresh_lr": 1e-3}  # fmt: skip
    cfg = TrainConfig(task=TASK.name, reward="motion-image-progress", reward_options=options,
                      steps=150, episode_steps=50, updates_per_episode=2, warmup_samples=50, batch_size=32,
                      eval_every=100, eval_episodes=1, eval_horizon=30, eval_early_steps=10, keep_replay=2,
                      agent=DDPGConfig(hidden_dim=16, feature_dim=8))  # fmt: skip
    whole = Trainer.create(cfg, tmp_path / "whole")
    try:
        assert whole.syncs_stage_model
        rows = whole.train()
        tuned = whole.sampler.workers[0].reward_model.potential.state_dict()
        evaluated = whole.reward_model.potential.state_dict()
    finally:
        whole.close()
    assert any(not torch.equal(tuned[k], original[k]) for k in original)
    assert all(torch.equal(evaluated[k], tuned[k]) for k in tuned)
    log = (tmp_path / "whole" / "potential-refresh.csv").read_text().splitlines()
    assert [line.split(",")[1] for line in log[1:]] == ["50", "100", "150"]
    again = evaluate_checkpoint(tmp_path / "whole")
    assert again["success_rate"] == rows[-1]["success_rate"]
    assert again["env_return"] == pytest.approx(rows[-1]["env_return"])

    crashed = tmp_path / "crashed"  # killed after its checkpoint at 100 samples
    shutil.copytree(tmp_path / "whole", crashed)
    shutil.rmtree(crashed / "checkpoints" / "ckpt-000000150")
    (crashed / "checkpoints" / "latest").write_text("ckpt-000000100")
    resumed = Trainer.resume(crashed)
    assert len((crashed / "potential-refresh.csv").read_text().splitlines()) == 1 + 2  # cut back to the checkpoint
    try:
        resumed.train()
        weights = resumed.sampler.workers[0].reward_model.potential.state_dict()
    finally:
        resumed.close()
    assert all(torch.equal(weights[k], tuned[k]) for k in tuned)
    assert (crashed / "potential-refresh.csv").read_text().splitlines() == log
    strip = [{k: v for k, v in row.items() if k != "wall_s"} for row in whole.run.read_metrics()]
    assert [{k: v for k, v in row.items() if k != "wall_s"} for row in resumed.run.read_metrics()] == strip
