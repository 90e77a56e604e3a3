r"""The three-layer feedforward network of Duyar & Merrill (1992), Fig. 5.

Every network of the two-level classifier is the same shape: an input layer of one
residual window (200 samples of 0.04 s, 8 s), one hidden layer of sigmoid units (20)
and sigmoid outputs (2 at the classifier level, 3 at the severity level), so each output
activation is a real number in (0, 1) as in the paper.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ssme_detect.classify._checks import check_count
from ssme_detect.core.errors import ConfigError, describe

__all__ = ["OUTPUTS", "FeedForward"]

#: Output units a network may have.
OUTPUTS = ("sigmoid", "linear", "softmax")


class FeedForward(torch.nn.Module):
    r"""Sigmoid network ``n_inputs -> n_hidden -> n_outputs`` with its input scaling.

    .. math::

        z &= (x - \mu) / \sigma, \\
        h &= \operatorname{sig}(W_1 z + b_1), \\
        y &= \operatorname{sig}(W_2 h + b_2),
        \qquad \operatorname{sig}(u) = \frac{1}{1 + e^{-u}},

    that is :math:`y = \operatorname{sig}(W_2\, \operatorname{sig}(W_1 z + b_1) + b_2)`,
    the paper's "three layers (including the input and output layers) feedforward
    network with nonlinear hidden and output units". The standardisation
    :math:`z = (x - \mu)/\sigma` is part of the network (buffers, so ``state_dict``
    saves and loads it); it is the identity until
    :meth:`set_input_scaling` is called (training does).

    ==================  ===================  ==========================
    symbol              attribute            shape
    ==================  ===================  ==========================
    :math:`W_1`         ``w1``               ``(n_hidden, n_inputs)``
    :math:`b_1`         ``b1``               ``(n_hidden,)``
    :math:`W_2`         ``w2``               ``(n_outputs, n_hidden)``
    :math:`b_2`         ``b2``               ``(n_outputs,)``
    :math:`\mu`         ``input_mean``       ``(n_inputs,)`` (buffer)
    :math:`\sigma`      ``input_scale``      ``(1,)`` (buffer)
    ==================  ===================  ==========================

    Parameters
    ----------
    n_inputs, n_hidden, n_outputs
        Layer sizes (paper: 200, 20, 2 or 3).
    seed
        Seed of the local :class:`torch.Generator` that draws the initial weights
        (Glorot-uniform, :math:`|w| \le \sqrt{6/(n_\text{in} + n_\text{out})}`; biases
        zero). The global torch RNG is neither used nor advanced.
    dtype
        Floating-point type of the weights (float64 by default: the networks are small,
        and double precision keeps training reproducible to the last bit on one machine).
    output
        ``"sigmoid"`` (the paper's output units); ``"linear"``, :math:`y = W_2 h + b_2`,
        for a regression head whose answer must not be squashed into (0, 1); or
        ``"softmax"``, :math:`y = \operatorname{softmax}(W_2 h + b_2)`, class
        probabilities that sum to one (trained on the cross-entropy).
    """

    w1: torch.nn.Parameter
    b1: torch.nn.Parameter
    w2: torch.nn.Parameter
    b2: torch.nn.Parameter
    input_mean: torch.Tensor
    input_scale: torch.Tensor

    def __init__(
        self,
        n_inputs: int,
        n_hidden: int,
        n_outputs: int,
        *,
        seed: int = 0,
        dtype: torch.dtype = torch.float64,
        output: str = "sigmoid",
    ) -> None:
        super().__init__()
        if output not in OUTPUTS:
            raise ConfigError(f"output must be one of {list(OUTPUTS)}; got {describe(output)}")
        self.output = output
        n_in = check_count("n_inputs", n_inputs)
        n_hid = check_count("n_hidden", n_hidden)
        n_out = check_count("n_outputs", n_outputs)
        seed = check_count("seed", seed, minimum=0)
        if seed >= 2**64:  # torch's generator takes 64 bits
            raise ConfigError(f"seed must be an integer below 2**64; got {seed}")
        if dtype not in (torch.float32, torch.float64):
            raise ConfigError(
                f"dtype must be torch.float32 or torch.float64; got {describe(dtype)}"
            )
        gen = torch.Generator().manual_seed(seed)
        self.w1 = torch.nn.Parameter(_glorot(n_hid, n_in, gen, dtype))
        self.b1 = torch.nn.Parameter(torch.zeros(n_hid, dtype=dtype))
        self.w2 = torch.nn.Parameter(_glorot(n_out, n_hid, gen, dtype))
        self.b2 = torch.nn.Parameter(torch.zeros(n_out, dtype=dtype))
        self.register_buffer("input_mean", torch.zeros(n_in, dtype=dtype))
        self.register_buffer("input_scale", torch.ones(1, dtype=dtype))

    @property
    def n_inputs(self) -> int:
        """Number of input nodes (samples per residual window)."""
        return int(self.w1.shape[1])

    @property
    def n_hidden(self) -> int:
        """Number of hidden sigmoid units."""
        return int(self.w1.shape[0])

    @property
    def n_outputs(self) -> int:
        """Number of output units."""
        return int(self.w2.shape[0])

    def set_input_scaling(self, mean: np.ndarray, scale: float) -> None:
        r"""Set :math:`\mu` (one value per input node) and :math:`\sigma` (one scale)."""
        mu = np.asarray(mean, dtype=np.float64)
        if mu.shape != (self.n_inputs,) or not np.isfinite(mu).all():
            raise ConfigError(
                f"mean must be a finite array of shape ({self.n_inputs},); got {describe(mean)}"
            )
        if not (math.isfinite(scale) and scale > 0.0):
            raise ConfigError(f"scale must be finite and > 0; got {describe(scale)}")
        with torch.no_grad():
            self.input_mean.copy_(torch.as_tensor(mu, dtype=self.input_mean.dtype))
            self.input_scale.fill_(float(scale))

    def standardise(self, x: torch.Tensor) -> torch.Tensor:
        r"""Standardised inputs :math:`z = (x - \mu) / \sigma`."""
        return (x - self.input_mean) / self.input_scale

    def propagate(self, z: torch.Tensor) -> torch.Tensor:
        r"""Output activations of standardised inputs ``z`` ``(n, n_inputs)``.

        .. math::  y = g(W_2\, \operatorname{sig}(W_1 z + b_1) + b_2)

        with :math:`g` the sigmoid (the paper's), the identity (``"linear"``) or the
        softmax (``"softmax"``).
        """
        y = self.pre_output(z)
        if self.output == "sigmoid":
            return torch.sigmoid(y)
        if self.output == "softmax":
            return torch.softmax(y, dim=-1)
        return y

    def pre_output(self, z: torch.Tensor) -> torch.Tensor:
        r"""The output units' input :math:`W_2 h + b_2` (logits) of standardised ``z``."""
        h = torch.sigmoid(torch.nn.functional.linear(z, self.w1, self.b1))
        return torch.nn.functional.linear(h, self.w2, self.b2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Output activations, shape ``(n, n_outputs)``, of inputs ``(n, n_inputs)``."""
        return self.propagate(self.standardise(x))

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """Output activations of a NumPy batch ``(n, n_inputs)``, as float64 NumPy.

        Runs without gradients on the network's device; the caller validates ``x``.
        """
        ref = self.w1
        with torch.no_grad():
            out = self(
                torch.as_tensor(
                    np.require(x, requirements=("W", "C")), dtype=ref.dtype, device=ref.device
                )
            )
        return np.asarray(out.cpu().numpy(), dtype=np.float64)


def _glorot(rows: int, cols: int, gen: torch.Generator, dtype: torch.dtype) -> torch.Tensor:
    bound = math.sqrt(6.0 / (rows + cols))
    return (
        (torch.rand(rows, cols, generator=gen, dtype=torch.float64) * 2.0 - 1.0)
        .mul_(bound)
        .to(dtype)
    )
