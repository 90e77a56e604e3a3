r"""Average run lengths of the CUSUM: the exact integral equation and Siegmund's formula.

For :math:`g_k = \max(0, g_{k-1} + X_k)` with i.i.d. :math:`X \sim N(\mu, \sigma^2)` and an
alarm at :math:`g_k \ge h`, the average run length :math:`L(z)` from :math:`g_0 = z`
solves the Fredholm equation (Page 1954; Crowder 1987)

.. math::
    L(z) = 1 + L(0)\,\Phi\!\left(\frac{-z-\mu}{\sigma}\right)
           + \int_0^h L(y)\,\frac{1}{\sigma}\varphi\!\left(\frac{y-z-\mu}{\sigma}\right)dy ,

solved here by Nyström's method with Gauss-Legendre nodes (the Markov-chain method of
Brook & Evans in its accurate, quadrature form). For the log-likelihood-ratio CUSUM of a
Gaussian shift of :math:`b` standard deviations the increments are
:math:`X \sim N(\mp b^2/2, b^2)` without / with the fault; the classic tabular CUSUM
with reference :math:`k = 0.5` and :math:`h = 5` (in standard deviations) is the case
:math:`b = 1`: ARL0 930.9, zero-state delay 10.38.

Siegmund's approximation (Basseville & Nikiforov 1993, sec. 5.2) with
:math:`h' = h + 1.166\,b` (the boundary moved out for the overshoot):

.. math::  \mathrm{ARL}_0 \approx \frac{2}{b^2}\left(e^{h'} - h' - 1\right),\qquad
           \bar\tau \approx \frac{2}{b^2}\left(e^{-h'} + h' - 1\right).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq
from scipy.stats import norm

from .._validate import check_positive
from ..errors import ConfigError

__all__ = ["cusum_arl", "llr_cusum_arl", "siegmund_arl", "threshold_for_arl0"]


def cusum_arl(h: float, mean: float, sd: float, *, start: float = 0.0, nodes: int = 96) -> float:
    """Exact average run length of the CUSUM with Gaussian increments ``N(mean, sd^2)``."""
    check_positive("h", h)
    check_positive("sd", sd)
    x, w = np.polynomial.legendre.leggauss(nodes)
    y = 0.5 * h * (x + 1.0)
    w = 0.5 * h * w
    # unknowns: L(0), L(y_1..y_N); equations at z = 0 and at the nodes
    z = np.concatenate([[0.0], y])
    kern = norm.pdf((y[None, :] - z[:, None] - mean) / sd) / sd * w[None, :]
    reset = norm.cdf((-z - mean) / sd)
    a = np.eye(nodes + 1)
    a[:, 0] -= reset
    a[:, 1:] -= kern
    sol = np.linalg.solve(a, np.ones(nodes + 1))
    if start == 0.0:
        return float(sol[0])
    if not 0.0 <= start < h:
        raise ConfigError(f"start must be in [0, h={h:g}); got {start!r}")
    k = norm.pdf((y - start - mean) / sd) / sd * w
    return float(1.0 + sol[0] * norm.cdf((-start - mean) / sd) + k @ sol[1:])


def llr_cusum_arl(h: float, b: float, *, fault: bool, nodes: int = 96) -> float:
    """ARL of the log-likelihood-ratio CUSUM for a Gaussian shift of ``b`` sigma.

    ``fault=False`` gives the mean time to a false alarm (ARL0), ``fault=True`` the
    zero-state detection delay (ARL1), both in samples.
    """
    b = abs(check_positive("|b|", abs(b)))
    k = 0.5 * b * b
    return cusum_arl(h, k if fault else -k, b, nodes=nodes)


def siegmund_arl(h: float, b: float, *, fault: bool) -> float:
    """Siegmund's approximation of the same ARLs (see the module notes)."""
    b = abs(check_positive("|b|", abs(b)))
    hp = h + 1.166 * b
    if fault:
        return 2.0 / b**2 * (math.exp(-hp) + hp - 1.0)
    return 2.0 / b**2 * (math.exp(hp) - hp - 1.0)


def threshold_for_arl0(
    arl0: float, b: float, *, two_sided: bool = False, method: str = "markov"
) -> float:
    """Threshold ``h`` (log-likelihood units) giving the mean time to false alarm ``arl0``.

    For a two-sided CUSUM (two one-sided ones, symmetric) :math:`1/\\mathrm{ARL} =
    1/\\mathrm{ARL}_+ + 1/\\mathrm{ARL}_-`, so each side gets ``2 * arl0``.
    """
    target = check_positive("arl0", arl0) * (2.0 if two_sided else 1.0)
    if target <= 1.0:
        raise ConfigError(f"arl0 must exceed 1 sample; got {arl0!r}")
    if method == "markov":

        def f(h: float) -> float:
            return math.log(llr_cusum_arl(h, b, fault=False)) - math.log(target)
    elif method == "siegmund":

        def f(h: float) -> float:
            return math.log(siegmund_arl(h, b, fault=False)) - math.log(target)
    else:
        raise ConfigError(f"method must be 'markov' or 'siegmund'; got {method!r}")
    hi = max(2.0 * math.log(target) + 5.0, 5.0)
    return float(brentq(f, 1e-6, hi, xtol=1e-10))
