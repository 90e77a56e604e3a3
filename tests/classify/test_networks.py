"""FeedForward: the paper's equations, seeded initialisation, input scaling."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ssme_detect.classify import FeedForward
from ssme_detect.core.errors import ConfigError


def _sigmoid(u: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-u))


def test_forward_is_the_two_sigmoid_layers_of_standardised_inputs() -> None:
    net = FeedForward(200, 20, 3, seed=4)
    rng = np.random.default_rng(0)
    mean, scale = rng.normal(size=200), 2.5
    net.set_input_scaling(mean, scale)
    with torch.no_grad():
        net.b1.copy_(torch.as_tensor(rng.normal(size=20)))
        net.b2.copy_(torch.as_tensor(rng.normal(size=3)))
    x = rng.normal(size=(7, 200))
    w1, b1 = net.w1.detach().numpy(), net.b1.detach().numpy()
    w2, b2 = net.w2.detach().numpy(), net.b2.detach().numpy()
    z = (x - mean) / scale
    expected = _sigmoid(w2 @ _sigmoid(w1 @ z.T + b1[:, None]) + b2[:, None]).T
    np.testing.assert_allclose(net.evaluate(x), expected, rtol=1e-12, atol=1e-14)
    assert (net.n_inputs, net.n_hidden, net.n_outputs) == (200, 20, 3)


def test_initialisation_is_seeded_glorot_and_leaves_the_global_rng_alone() -> None:
    state = torch.random.get_rng_state()
    a, b, c = (
        FeedForward(200, 20, 2, seed=1),
        FeedForward(200, 20, 2, seed=1),
        FeedForward(200, 20, 2, seed=2),
    )
    assert torch.equal(torch.random.get_rng_state(), state)
    assert torch.equal(a.w1, b.w1)
    assert torch.equal(a.w2, b.w2)
    assert not torch.equal(a.w1, c.w1)
    bound = np.sqrt(6.0 / (200 + 20))
    assert a.w1.abs().max().item() <= bound
    assert a.w1.abs().max().item() > 0.9 * bound  # uniform over the whole range
    assert torch.count_nonzero(a.b1).item() == 0


def test_input_scaling_travels_in_the_state_dict() -> None:
    net = FeedForward(5, 3, 2)
    net.set_input_scaling(np.arange(5.0), 3.0)
    state = net.state_dict()
    assert torch.equal(state["input_mean"], torch.arange(5.0, dtype=torch.float64))
    assert state["input_scale"].item() == 3.0
    assert {k for k, _ in net.named_parameters()} == {"w1", "b1", "w2", "b2"}


@pytest.mark.parametrize(
    ("sizes", "seed", "match"),
    [
        ((0, 3, 2), 0, "n_inputs must be an integer >= 1; got 0"),
        ((4, 2.5, 2), 0, "n_hidden must be an integer >= 1; got 2.5"),
        ((4, 3, 2), -1, "seed must be an integer >= 0; got -1"),
    ],
)
def test_bad_sizes_name_the_argument(sizes: tuple[int, int, int], seed: int, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        FeedForward(*sizes, seed=seed)


def test_bad_scaling_is_refused() -> None:
    net = FeedForward(4, 3, 2)
    with pytest.raises(ConfigError, match=r"mean must be a finite array of shape \(4,\)"):
        net.set_input_scaling(np.zeros(3), 1.0)
    with pytest.raises(ConfigError, match=r"scale must be finite and > 0; got 0\.0"):
        net.set_input_scaling(np.zeros(4), 0.0)


def test_linear_output_is_not_squashed() -> None:
    net = FeedForward(3, 4, 1, seed=1, output="linear")
    with torch.no_grad():
        net.b2.fill_(5.0)
    x = np.zeros((2, 3))
    assert np.all(net.evaluate(x) > 1.0)  # a sigmoid output could not exceed 1
    with pytest.raises(ConfigError, match="output must be one of"):
        FeedForward(3, 4, 1, output="relu")
