r"""Deterministic full-batch back-propagation for one :class:`FeedForward` network.

The paper assigns the weights "using the generalized back propagation algorithm"
(Duyar & Merrill 1992, after Dietz et al. 1989): the gradient of the squared output
error is propagated back through the network. Here the whole training set is one batch
and the step is Adam's, on the objective

.. math::

    J(W_1, b_1, W_2, b_2) = \frac{1}{n k} \sum_{j=1}^{n} \lVert y(x_j) - t_j \rVert^2
        + \frac{\lambda}{2} \left( \lVert W_1 \rVert_F^2 + \lVert W_2 \rVert_F^2 \right),

the mean squared error over the :math:`n` windows and :math:`k` outputs plus an L2
penalty :math:`\lambda` (``weight_decay``) on the weights (not the biases). The penalty
keeps the sigmoid units out of saturation, so a window between two training severities
gets graded activations on both: that is what makes the severity level's weighted
average interpolate instead of snapping to the nearest training severity.

Training is reproducible: the initial weights come from a local generator seeded by
``seed``, a full batch has no sampling, and nothing global is touched (the torch RNG,
``torch.use_deterministic_algorithms`` and the thread settings are left as they are).
On the CPU, the same seed and data give bit-identical weights on one machine.

Cost: 300 steps of a 200-20-2 network on 280 windows take about 0.2 s on an idle core,
so the six networks of the paper train in about 1 s. When other processes hold the
cores, torch's OpenMP worker threads wait for them and a step can take several times
longer; a caller that runs many fits side by side should limit torch's threads itself
(``torch.set_num_threads(1)`` per worker). This module leaves that setting alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from ssme_detect.classify._checks import check_count, check_device, check_matrix
from ssme_detect.classify.networks import FeedForward
from ssme_detect.core.errors import DataError
from ssme_detect.core.validate import check_in_range, check_positive

__all__ = [
    "EPOCHS",
    "LEARNING_RATE",
    "TOL",
    "WEIGHT_DECAY",
    "TrainReport",
    "input_scaling",
    "train_network",
]

#: Default number of full-batch Adam steps (about 0.2 s for a 200-20-2 network on
#: 300 windows on one CPU core).
EPOCHS = 300
#: Default Adam step size.
LEARNING_RATE = 0.03
#: Default L2 penalty :math:`\lambda` on the weights.
WEIGHT_DECAY = 1e-3
#: Default early stop: training ends once the mean squared error is at most this.
TOL = 1e-4


@dataclass(frozen=True)
class TrainReport:
    """How the training of one network went.

    Attributes
    ----------
    epochs
        Full-batch steps taken.
    initial_mse, mse
        Mean squared output error before and after training.
    objective
        Final value of the objective: the mean squared error (the cross-entropy for
        softmax outputs) plus the L2 penalty.
    converged
        True when training stopped early because ``mse <= tol``; False when it used
        all ``epochs`` (usual with the default penalty, which keeps outputs off 0 and 1).
    """

    epochs: int
    initial_mse: float
    mse: float
    objective: float
    converged: bool


def input_scaling(x: np.ndarray) -> tuple[np.ndarray, float]:
    r"""Per-sample mean :math:`\mu` and one scale :math:`\sigma` of the training windows.

    .. math::

        \mu_i = \frac{1}{n} \sum_j x_{ji}, \qquad
        \sigma = \Big( \frac{1}{n m} \sum_{j, i} (x_{ji} - \mu_i)^2 \Big)^{1/2}.

    One scale for the whole window (rather than one per sample) keeps the shape of the
    residual transient and does not inflate the samples before the fault onset, which
    hold only noise.

    Raises
    ------
    DataError
        When all windows are identical (:math:`\sigma = 0`): there is nothing to learn.
    """
    mu = x.mean(axis=0)
    scale = float(np.sqrt(np.mean((x - mu) ** 2)))
    if not scale > 0.0:
        raise DataError(f"x has zero spread: all {x.shape[0]} training windows are identical")
    return mu, scale


def train_network(
    x: np.ndarray,
    targets: np.ndarray,
    *,
    hidden: int = 20,
    seed: int = 0,
    epochs: int = EPOCHS,
    lr: float = LEARNING_RATE,
    weight_decay: float = WEIGHT_DECAY,
    tol: float = TOL,
    device: str = "cpu",
    output: str = "sigmoid",
) -> tuple[FeedForward, TrainReport]:
    """Train a ``n_inputs -> hidden -> n_outputs`` sigmoid network on ``(x, targets)``.

    Parameters
    ----------
    x
        Training windows, ``(n, n_inputs)``, finite.
    targets
        Target activations, ``(n, n_outputs)``, in [0, 1] (one-hot rows in the paper);
        any finite values for ``output="linear"``.
    hidden
        Hidden sigmoid units (paper: 20).
    seed
        Seed of the initial weights (see :class:`FeedForward`).
    epochs
        Most full-batch Adam steps.
    lr
        Adam step size.
    weight_decay
        L2 penalty :math:`\\lambda` on the weights (see the module docstring); 0 for none.
    tol
        Stop once the mean squared error is at most ``tol``.
    device
        "cpu" or "cuda" (ConfigError when CUDA is asked for but not available).
    output
        Output units: ``"sigmoid"`` (the paper's, on the squared error), ``"linear"``
        (regression, squared error) or ``"softmax"`` (classification: the
        cross-entropy :math:`-\\frac1n \\sum_j \\log y_{c_j}(x_j)` of the target
        classes :math:`c_j = \\arg\\max t_j` replaces the squared error in :math:`J`).

    Returns
    -------
    net : FeedForward
        The trained network, in evaluation mode, on ``device``, with its input
        scaling (:func:`input_scaling` of ``x``) set.
    report : TrainReport
        Steps taken and final errors.
    """
    xs = check_matrix("x", x)
    ts = check_matrix("targets", targets, n_rows=xs.shape[0])
    if output != "linear" and (ts.min() < 0.0 or ts.max() > 1.0):
        raise DataError(
            f"targets must lie in [0, 1] (sigmoid activations); got values in "
            f"[{ts.min():g}, {ts.max():g}]"
        )
    n_hidden = check_count("hidden", hidden)
    n_epochs = check_count("epochs", epochs)
    step = check_positive("lr", lr)
    lam = check_in_range("weight_decay", weight_decay, 0.0, math.inf)
    stop = check_in_range("tol", tol, 0.0, math.inf)
    dev = check_device(device)

    net = FeedForward(xs.shape[1], n_hidden, ts.shape[1], seed=seed, output=output)
    net.set_input_scaling(*input_scaling(xs))
    net.to(dev)
    # Standardise once, outside the loop: besides saving work, this keeps every op of a
    # step on a few hundred windows below ATen's parallel grain size (32768 elements),
    # so a step stays ~1 ms even when other processes hold the cores (a per-step
    # standardisation of 280 x 200 inputs made it ~17 ms on 2 busy cores).
    with torch.no_grad():
        zt = net.standardise(
            torch.as_tensor(np.require(xs, requirements=("W", "C")), dtype=net.w1.dtype, device=dev)
        )
    tt = torch.as_tensor(np.require(ts, requirements=("W", "C")), dtype=net.w1.dtype, device=dev)
    opt = torch.optim.Adam(net.parameters(), lr=step)

    def penalty() -> torch.Tensor:
        return 0.5 * lam * (net.w1.square().sum() + net.w2.square().sum())

    taken = 0
    initial_mse = math.nan
    labels = tt.argmax(dim=1) if output == "softmax" else None
    while True:
        opt.zero_grad(set_to_none=True)
        if labels is None:
            err = torch.mean((net.propagate(zt) - tt) ** 2)
            fit = err
        else:  # cross-entropy on the logits; the squared error is reported alike
            logits = net.pre_output(zt)
            fit = torch.nn.functional.cross_entropy(logits, labels)
            err = torch.mean((torch.softmax(logits, dim=1) - tt) ** 2)
        mse = float(err.item())  # of the current weights
        if taken == 0:
            initial_mse = mse
        if mse <= stop or taken == n_epochs:
            break
        (fit + penalty()).backward()
        opt.step()
        taken += 1
    net.eval()
    with torch.no_grad():
        objective = float(fit.item()) + float(penalty().item())
    return net, TrainReport(
        epochs=taken,
        initial_mse=initial_mse,
        mse=mse,
        objective=objective,
        converged=mse <= stop,
    )
