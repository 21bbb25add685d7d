"""``clipmotion grid --backend ray`` on an existing Ray cluster (a local head on 127.0.0.1).

The head is started with ``ray start --head --block`` in its own process group and ended by
killing that group, not with ``ray stop``: ``ray stop`` ends every Ray process of the
machine, including other people's.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from test_grid import STEPS, TINY

RAY = Path(sys.executable).with_name("ray")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_grid_runs_on_an_existing_cluster(tmp_path):
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="ray-", dir="/tmp")  # short: Ray's socket paths must fit in 107 bytes
    # a head on 127.0.0.1 only, for this test: no auth token to hand out (a real cluster keeps
    # Ray's token authentication; see the README's multi-machine recipe)
    env = {**{k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}, "RAY_AUTH_MODE": "disabled"}
    head = subprocess.Popen(
        [str(RAY), "start", "--head", "--block", "--node-ip-address", "127.0.0.1", "--port", str(port),
         "--num-cpus", "2", "--include-dashboard=false", "--disable-usage-stats", "--temp-dir", temp],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
    )  # fmt: skip
    try:
        address = f"127.0.0.1:{port}"
        deadline = time.time() + 120
        while subprocess.run([str(RAY), "status", "--address", address], env=env, capture_output=True).returncode:
            assert head.poll() is None, f"ray head exited: {head.stdout.read()[-2000:]}"
            assert time.time() < deadline, "ray head did not come up"
            time.sleep(1)
        out = tmp_path / "grid"
        cmd = [
            sys.executable, "-m", "clipmotion.cli", "grid", "--tasks", "button-press-v3", "--rewards", "motion-state",
            "--seeds", "0", "--steps", str(STEPS), "--eval-every", "150", "--out", str(out), "--backend", "ray",
            "--cpus-per-trial", "1", "--train", json.dumps(TINY),
        ]  # fmt: skip
        # RAY_ADDRESS alone used to fail: "num_cpus and num_gpus must not be provided"
        done = subprocess.run(cmd, env={**env, "RAY_ADDRESS": address}, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-3000:]
        run = out / "runs" / "button-press-v3" / "motion-state" / "seed0"
        rows = (run / "metrics.csv").read_text().strip().splitlines()[1:]
        assert [r.split(",")[0] for r in rows] == ["0", "150", "300"]
        assert (out / "tune" / "grid").is_dir()  # Tune's storage_path, in the driver's grid folder
        # --ray-address names the cluster too; the finished trial is not run again
        again = subprocess.run([*cmd, "--ray-address", address], env=env, capture_output=True, text=True, timeout=120)
        assert again.returncode == 0, again.stderr[-3000:]
        assert "1 finished · 0 to run" in again.stdout + again.stderr
        # `train --backend ray` joins the cluster as well (it used to pass num_cpus to ray.init)
        train = [
            sys.executable, "-m", "clipmotion.cli", "train", "--task", "button-press-v3", "--steps", "200",
            "--episode-steps", "50", "--warmup", "100", "--updates-per-episode", "2", "--batch-size", "32",
            "--eval-every", "200", "--eval-episodes", "1", "--eval-horizon", "60", "--backend", "ray",
            "--workers", "2", "--agent", "hidden_dim=32", "--out", str(tmp_path / "train"), "--no-progress",
        ]  # fmt: skip
        trained = subprocess.run(train, env={**env, "RAY_ADDRESS": address}, capture_output=True, text=True,
                                 timeout=300)  # fmt: skip
        assert trained.returncode == 0, trained.stderr[-3000:]
        rows = (tmp_path / "train" / "metrics.csv").read_text().strip().splitlines()[1:]
        assert [r.split(",")[0] for r in rows] == ["0", "200"]
    finally:
        if head.poll() is None:
            os.killpg(head.pid, signal.SIGTERM)  # `ray start --block` ends the head's processes
            try:
                head.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(head.pid, signal.SIGKILL)
                head.wait()
        shutil.rmtree(temp, ignore_errors=True)


def test_init_ray_joins_a_cluster_without_num_cpus(monkeypatch):
    """The one ``ray.init`` of the package: a local Ray gets ``num_cpus``; a cluster (an address,
    else ``$RAY_ADDRESS``) must not; an initialised Ray is left alone."""
    import ray

    from clipmotion.ray_cluster import init_ray

    calls: list[dict] = []
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", lambda **kw: calls.append(kw))
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert init_ray(2, log_to_driver=False) is None
    assert calls[-1] == {"num_cpus": 2, "include_dashboard": False, "log_to_driver": False}
    monkeypatch.setenv("RAY_ADDRESS", "10.0.0.1:6379")
    assert init_ray(2) == "10.0.0.1:6379" and calls[-1] == {"address": "10.0.0.1:6379"}
    assert init_ray(2, "head:6379") == "head:6379" and calls[-1] == {"address": "head:6379"}
    monkeypatch.setattr(ray, "is_initialized", lambda: True)
    init_ray(2)
    assert len(calls) == 3
