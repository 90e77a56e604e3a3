"""train_network: reproducible, leaves global state alone, learns, validates its input."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ssme_detect.classify import input_scaling, train_network
from ssme_detect.core.errors import ConfigError, DataError


def _problem(n: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Two Gaussian clouds in 30 dimensions, one-hot targets."""
    rng = np.random.default_rng(seed)
    label = np.arange(n) % 2
    x = rng.normal(size=(n, 30)) + 1.5 * label[:, None]
    return x, np.eye(2)[label]


def test_same_seed_gives_identical_weights_and_another_seed_different_ones() -> None:
    x, t = _problem()
    a, ra = train_network(x, t, hidden=8, seed=3, epochs=50)
    b, rb = train_network(x, t, hidden=8, seed=3, epochs=50)
    c, _ = train_network(x, t, hidden=8, seed=4, epochs=50)
    for key, value in a.state_dict().items():
        assert torch.equal(value, b.state_dict()[key]), key
    assert ra == rb
    assert not torch.equal(a.w1, c.w1)
    np.testing.assert_array_equal(a.evaluate(x), b.evaluate(x))


def test_training_touches_no_global_torch_or_numpy_state() -> None:
    x, t = _problem()
    # the legacy global NumPy state is exactly what must stay untouched
    torch_rng, numpy_rng = torch.random.get_rng_state(), np.random.get_state(legacy=False)  # noqa: NPY002
    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    grad = torch.is_grad_enabled()
    train_network(x, t, hidden=4, seed=0, epochs=5)
    assert torch.equal(torch.random.get_rng_state(), torch_rng)
    after = np.random.get_state(legacy=False)  # noqa: NPY002
    assert after["state"]["pos"] == numpy_rng["state"]["pos"]
    assert np.array_equal(after["state"]["key"], numpy_rng["state"]["key"])
    assert torch.get_num_threads() == threads
    assert torch.are_deterministic_algorithms_enabled() == deterministic
    assert torch.is_grad_enabled() == grad


def test_training_lowers_the_error_and_separates_the_classes() -> None:
    x, t = _problem()
    net, report = train_network(x, t, hidden=8, seed=0, epochs=200)
    assert report.epochs == 200
    assert not report.converged
    assert report.mse < 0.25 * report.initial_mse
    assert report.objective > report.mse  # the L2 penalty is part of the objective
    assert np.mean(net.evaluate(x).argmax(axis=1) == t.argmax(axis=1)) == 1.0
    assert not net.training  # returned in evaluation mode


def test_early_stop_on_the_error_tolerance() -> None:
    x, t = _problem()
    _, report = train_network(x, t, hidden=8, seed=0, epochs=500, weight_decay=0.0, tol=0.05)
    assert report.converged
    assert report.mse <= 0.05
    assert report.epochs < 500
    _, at_once = train_network(x, t, hidden=8, seed=0, epochs=500, tol=1.0)
    assert at_once.converged
    assert at_once.epochs == 0


def test_input_scaling_is_a_per_sample_mean_and_one_scale() -> None:
    x = np.array([[1.0, 10.0], [3.0, 14.0]])
    mean, scale = input_scaling(x)
    np.testing.assert_array_equal(mean, [2.0, 12.0])
    assert scale == pytest.approx(np.sqrt((1 + 1 + 4 + 4) / 4))
    with pytest.raises(DataError, match="zero spread"):
        input_scaling(np.ones((3, 4)))


@pytest.mark.parametrize(
    ("x", "t", "kwargs", "error", "match"),
    [
        (np.ones(5), np.ones((5, 2)), {}, DataError, r"x must be a real array of shape \(n, m\)"),
        (np.full((4, 3), np.nan), np.ones((4, 2)), {}, DataError, "x must be finite; got nan"),
        (np.eye(4), np.ones((3, 2)), {}, DataError, "targets must have 4 rows"),
        (np.eye(4), np.full((4, 2), 2.0), {}, DataError, r"targets must lie in \[0, 1\]"),
        (np.eye(4), np.eye(4)[:, :2], {"hidden": 0}, ConfigError, "hidden must be an integer >= 1"),
        (np.eye(4), np.eye(4)[:, :2], {"lr": -1.0}, ConfigError, "lr must be > 0"),
        (np.eye(4), np.eye(4)[:, :2], {"weight_decay": -1}, ConfigError, "weight_decay must be in"),
        (np.eye(4), np.eye(4)[:, :2], {"device": "tpu"}, ConfigError, "device must be 'cpu'"),
    ],
)
def test_bad_input_names_the_argument(
    x: np.ndarray, t: np.ndarray, kwargs: dict[str, object], error: type[Exception], match: str
) -> None:
    with pytest.raises(error, match=match):
        train_network(x, t, **kwargs)


def test_cuda_requested_without_cuda_is_a_config_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    x, t = _problem()
    with pytest.raises(
        ConfigError, match=r"device='cuda' was requested but torch.cuda.is_available"
    ):
        train_network(x, t, device="cuda")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_training_matches_the_cpu() -> None:
    x, t = _problem()
    cpu, _ = train_network(x, t, hidden=8, seed=0, epochs=100)
    gpu, _ = train_network(x, t, hidden=8, seed=0, epochs=100, device="cuda")
    assert gpu.w1.device.type == "cuda"
    np.testing.assert_allclose(gpu.evaluate(x), cpu.evaluate(x), atol=1e-6)


def test_softmax_outputs_train_on_the_cross_entropy_and_sum_to_one() -> None:
    rng = np.random.default_rng(4)
    x = np.concatenate([rng.normal(-1.0, 0.3, (40, 5)), rng.normal(1.0, 0.3, (40, 5))])
    t = np.repeat(np.eye(2), 40, axis=0)
    net, rep = train_network(x, t, hidden=4, epochs=200, output="softmax", tol=0.0)
    p = net.evaluate(x)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    assert np.mean(p.argmax(axis=1) == t.argmax(axis=1)) == 1.0  # separated by 6 sd
    assert rep.mse < rep.initial_mse
