r"""Average run lengths of the CUSUM: the exact integral equation and Siegmund's formula.

For :math:`g_k = \max(0, g_{k-1} + X_k)` with i.i.d. :math:`X \sim N(\mu, \sigma^2)` and an
alarm at :math:`g_k \ge h`, the average run length :math:`L(z)` from :math:`g_0 = z`
solves the Fredholm equation (Page 1954; Crowder 1987)

.. math::
    L(z) = 1 + L(0)\,\Phi\!\left(\frac{-z-\mu}{\sigma}\right)
           + \int_0^h L(y)\,\frac{1}{\sigma}\varphi\!\left(\frac{y-z-\mu}{\sigma}\right)dy ,

solved here by Nyström's method with Gauss-Legendre nodes (:func:`cusum_arl`, the
Markov-chain method of Brook & Evans in its accurate, quadrature form). The Markov chain
itself (Brook & Evans 1972) is :func:`brook_evans_arl`: :math:`[0, h)` is cut into
:math:`N` cells of width :math:`w = h/(N - 1/2)` whose centres :math:`c_i = i\,w` are the
states (state 0 holds the reset at zero), with transition probabilities

.. math::
    P_{i0} = \Phi\!\left(\frac{w/2 - c_i - \mu}{\sigma}\right),\qquad
    P_{ij} = \Phi\!\left(\frac{c_j + w/2 - c_i - \mu}{\sigma}\right)
           - \Phi\!\left(\frac{c_j - w/2 - c_i - \mu}{\sigma}\right),

and the vector of run lengths :math:`L = (I - P)^{-1}\mathbf 1`; its error falls as
:math:`N^{-2}`, so a Richardson step on :math:`N` and :math:`2N` removes the leading term.

For the log-likelihood-ratio CUSUM of a Gaussian shift of :math:`b` standard deviations
the increments are :math:`X \sim N(\mp b^2/2, b^2)` without / with the fault; the classic
tabular CUSUM with reference :math:`k = 0.5` and :math:`h = 5` (in standard deviations) is the case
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

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.validate import check_positive

__all__ = [
    "H_FLOOR",
    "achieved_arl0",
    "brook_evans_arl",
    "cusum_arl",
    "llr_cusum_arl",
    "siegmund_arl",
    "threshold_for_arl0",
]


H_FLOOR = 1e-6  # the smallest threshold threshold_for_arl0 returns (log-likelihood units)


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
        raise ConfigError(f"start must be in [0, h={h:g}); got {describe(start)}")
    k = norm.pdf((y - start - mean) / sd) / sd * w
    return float(1.0 + sol[0] * norm.cdf((-start - mean) / sd) + k @ sol[1:])


def brook_evans_arl(
    h: float, mean: float, sd: float, *, states: int = 200, richardson: bool = True
) -> float:
    """Zero-state average run length by the Brook-Evans Markov chain (module notes)."""
    check_positive("h", h)
    check_positive("sd", sd)
    if not isinstance(states, int) or states < 2:
        raise ConfigError(f"states must be an integer >= 2; got {describe(states)}")

    def chain(n: int) -> float:
        w = h / (n - 0.5)
        c = np.arange(n) * w
        upper = norm.cdf((c[None, :] + 0.5 * w - c[:, None] - mean) / sd)
        lower = norm.cdf((c[None, :] - 0.5 * w - c[:, None] - mean) / sd)
        p = upper - lower
        p[:, 0] = upper[:, 0]  # everything below w/2 resets to the zero state
        return float(np.linalg.solve(np.eye(n) - p, np.ones(n))[0])

    coarse = chain(states)
    if not richardson:
        return coarse
    return (4.0 * chain(2 * states) - coarse) / 3.0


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

    The ARL grows with ``h`` from its value at :math:`h = 0`, where the CUSUM alarms on the
    first sample whose log-likelihood ratio is positive: under no fault that ratio is
    :math:`N(-b^2/2, b^2)`, so :math:`\\mathrm{ARL}_0(0) = 1/\\Phi(-b/2)`. A shift so large
    that this already exceeds the target (:math:`b \\ge 2\\,\\Phi^{-1}(1 - 1/\\mathrm{ARL}_0)`,
    about 8.6 for a one-sided :math:`10^5` samples) needs no accumulation: the threshold is
    the floor :data:`H_FLOOR` (:math:`10^{-6}`, since the statistic alarms at
    :math:`S \\ge h` and :math:`h = 0` would alarm at once), the test is in effect a
    one-sample likelihood-ratio test, and its false alarms are rarer than asked
    (:func:`achieved_arl0` gives the mean time it has). Otherwise the root is bracketed by
    doubling ``h`` from 1, so a large target never leaves the bracket.
    """
    target = check_positive("arl0", arl0) * (2.0 if two_sided else 1.0)
    if target <= 1.0:
        raise ConfigError(f"arl0 must exceed 1 sample; got {describe(arl0)}")
    bb = abs(check_positive("|b|", abs(b)))
    if method == "markov":

        def arl(h: float) -> float:
            return llr_cusum_arl(h, bb, fault=False)
    elif method == "brook-evans":

        def arl(h: float) -> float:
            return brook_evans_arl(h, -0.5 * bb * bb, bb)
    elif method == "siegmund":

        def arl(h: float) -> float:
            return siegmund_arl(h, bb, fault=False)
    else:
        raise ConfigError(
            f"method must be 'markov', 'brook-evans' or 'siegmund'; got {describe(method)}"
        )
    if 1.0 / float(norm.sf(0.5 * bb)) >= target:
        return H_FLOOR

    def f(h: float) -> float:
        return math.log(max(arl(h), 1.0)) - math.log(target)

    lo, hi = H_FLOOR, 1.0
    if f(lo) >= 0.0:  # an approximation (Siegmund) above the target already at the floor
        return H_FLOOR
    for _ in range(64):
        if f(hi) > 0.0:
            break
        lo, hi = hi, 2.0 * hi
    else:  # pragma: no cover - ARL0 >= exp(h) / ..., so a doubling always passes the target
        raise ConfigError(f"arl0: no threshold reaches {describe(arl0)} samples")
    return float(brentq(f, lo, hi, xtol=1e-10))


def achieved_arl0(h: float, b: float, *, two_sided: bool = False) -> float:
    """Mean time to false alarm (samples) of the LLR CUSUM with threshold ``h``.

    At the floor :data:`H_FLOOR` it is the one-sample test's
    :math:`1/\\Phi(-(h + b^2/2)/b)` (halved for two sides); above, the integral equation
    of :func:`llr_cusum_arl`.
    """
    h = check_positive("h", h)
    bb = abs(check_positive("|b|", abs(b)))
    if h <= H_FLOOR:
        one = 1.0 / float(norm.sf((h + 0.5 * bb * bb) / bb))
    else:
        one = llr_cusum_arl(h, bb, fault=False)
    return one / 2.0 if two_sided else one
