"""Sampling on Ray actors gives the same samples as serial sampling, bit for bit."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from visuomotor import envs
from visuomotor.controllers import initial_controller
from visuomotor.sampling import RaySampler, SerialSampler


@pytest.fixture(scope="module")
def task():
    return envs.make("peg2d", short=30)


def _controller(task):
    agent = envs.make_agent(task)
    x0 = np.asarray(agent.reset(0).x)
    return initial_controller(x0, task.dU, task.T, task.dt,
                              state_order=agent.actuated_state_order())


def test_zero_workers_is_refused(task):
    with pytest.raises(ValueError, match="serial"):
        RaySampler(task, workers=0)


@pytest.fixture
def ray_cluster():
    """A Ray head started beforehand (as on a cluster): its address."""
    import os
    import secrets
    import shutil
    import socket
    import subprocess
    import sys
    import tempfile

    # Ray's sockets live under its temp dir: a pytest tmp_path is too long for them.
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")
    ray_cli = shutil.which("ray") or os.path.join(os.path.dirname(sys.executable), "ray")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # As a cluster is set up since Ray 2.61 (token authentication, its default for
    # `ray start`): one token for every node and for the driver, here this process.
    auth = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    saved = {key: os.environ.get(key) for key in auth}
    os.environ.update(auth)
    env = {**os.environ, "RAY_ENABLE_UV_RUN_RUNTIME_ENV": "0"}
    started = subprocess.run([ray_cli, "start", "--head", f"--port={port}", "--num-cpus=2",
                              "--node-ip-address=127.0.0.1", "--include-dashboard=false",
                              "--disable-usage-stats", f"--temp-dir={temp}"],
                             capture_output=True, text=True, env=env, timeout=120)
    try:
        assert started.returncode == 0, started.stdout + started.stderr
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, env=env, timeout=120)
        shutil.rmtree(temp, ignore_errors=True)
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@pytest.mark.slow
def test_ray_actors_on_a_cluster_sample_and_train_as_serial_sampling_bit_for_bit(
        task, ray_cluster, tmp_path):
    """On a Ray cluster reached by its address: on each condition the actors' samples
    equal serial sampling's to the last bit; two iterations of `visuomotor train` on 2
    actors give the same metrics (distances, costs, KL, eta) as serial training, and the
    run resumes with another number of workers. (One cluster for both: each Ray start
    costs half a minute of the suite.)"""
    from visuomotor.config import from_dict
    from visuomotor.train import train

    controller = _controller(task)
    key = jax.random.PRNGKey(3)
    serial_sampler = SerialSampler(envs.make_agent(task))
    with RaySampler(task, workers=2, address=ray_cluster) as sampler:
        for condition in (0, 1):
            expected = serial_sampler.sample(condition, controller, 5, key)
            got = sampler.sample(condition, controller, 5, key)
            for field in ("x", "u", "ee", "ee_jac"):
                np.testing.assert_array_equal(getattr(got, field), getattr(expected, field))
            assert not np.array_equal(got.x[0], got.x[1])  # the noise differs per rollout

    base = {"name": "serial", "task": "peg2d", "task_options": {"short": 30},
            "algorithm": {"iterations": 2, "samples_per_condition": 3}}
    serial = train(from_dict(base), tmp_path, progress=False, video=False).metrics()
    parallel_config = from_dict({**base, "name": "ray", "sampling": {
        "workers": 2, "ray_address": ray_cluster}})
    parallel = train(parallel_config, tmp_path, progress=False, video=False).metrics()
    for a, b in zip(serial, parallel, strict=True):
        for name in ("distance", "cost", "kl", "eta", "step_mult"):
            assert a[name] == b[name], name
    resumed = train(parallel_config.replace(
        sampling=parallel_config.sampling.__class__(workers=0),
        algorithm=parallel_config.algorithm.__class__(
            **{**vars(parallel_config.algorithm), "iterations": 3})),
        tmp_path, resume=True, progress=False, video=False)
    assert len(resumed.metrics()) == 3
