r"""Synthetic stuck-valve residual windows, and one fitted classifier per session.

The windows mimic the paper's (Fig. 4): 200 samples at 0.04 s (8 s), with a fault
transient starting at a random onset :math:`t_0 \sim U(0, 2)` s plus white noise. A
valve that sticks at a lower angle is further from its commanded position, so the
residual amplitude grows linearly as the stuck angle drops below a reference angle
:math:`s_\mathrm{ref}`, :math:`A = g\,(s_\mathrm{ref} - s)`; severity is thus a smooth
function of the window, and interpolating between training severities is meaningful.
With :math:`\tau = \max(t - t_0, 0)`:

=========  ====================================================  ===========================
valve      Pc residual (psia)                                    MR residual
=========  ====================================================  ===========================
OPOV       :math:`-A (1 - e^{-\tau/0.3})`, A = 2 (56 - s)        :math:`-0.004 (56 - s)` times
                                                                 the same rise
FPOV       :math:`-A (0.3 + 0.7 e^{-\tau/1.0})(1 - e^{-\tau/0.1})`  :math:`+0.003 (64 - s)
           A = 2 (64 - s): a fast dip that recovers to 30 %      (1 - e^{-\tau/0.8})`
=========  ====================================================  ===========================

Noise: 1 psia on Pc, 0.002 on MR. OPOV and FPOV differ in the Pc shape (a monotone
first-order rise against a dip and partial recovery) and in the MR sign (less oxidizer
lowers the mixture ratio; less fuel raises it), so each network alone can tell them
apart.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from ssme_detect.classify import TwoLevelClassifier

DT = 0.04
N_INPUTS = 200
SEVERITIES = {"opov": (45.0, 47.0, 50.0), "fpov": (53.0, 57.0, 59.5)}
PER_SEVERITY = 40  # training windows per (valve, severity), and of "none"

Windows = Callable[[str, float, int, np.random.Generator], tuple[np.ndarray, np.ndarray]]


def residual_windows(
    valve: str, severity: float, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` synthetic (Pc, MR) residual windows ``(n, 200)`` of ``valve`` stuck at ``severity``."""
    t = np.arange(N_INPUTS) * DT
    tau = np.clip(t[None, :] - rng.uniform(0.0, 2.0, size=(n, 1)), 0.0, None)
    if valve == "opov":
        rise = 1.0 - np.exp(-tau / 0.3)
        pc = -2.0 * (56.0 - severity) * rise
        mr = -0.004 * (56.0 - severity) * rise
    elif valve == "fpov":
        dip = (0.3 + 0.7 * np.exp(-tau / 1.0)) * (1.0 - np.exp(-tau / 0.1))
        pc = -2.0 * (64.0 - severity) * dip
        mr = 0.003 * (64.0 - severity) * (1.0 - np.exp(-tau / 0.8))
    elif valve == "none":
        pc = mr = np.zeros((n, N_INPUTS))
    else:
        raise ValueError(valve)
    return pc + rng.normal(0.0, 1.0, (n, N_INPUTS)), mr + rng.normal(0.0, 0.002, (n, N_INPUTS))


def training_data(
    rng: np.random.Generator, per: int = PER_SEVERITY
) -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray]:
    """``per`` windows at each training severity of each valve, and ``per`` fault-free."""
    pcs, mrs, valves, sevs = [], [], [], []
    for valve, levels in SEVERITIES.items():
        for s in levels:
            pc, mr = residual_windows(valve, s, per, rng)
            pcs.append(pc)
            mrs.append(mr)
            valves += [valve] * per
            sevs += [s] * per
    pc, mr = residual_windows("none", np.nan, per, rng)
    pcs.append(pc)
    mrs.append(mr)
    valves += ["none"] * per
    sevs += [np.nan] * per
    return np.vstack(pcs), np.vstack(mrs), valves, np.asarray(sevs)


@pytest.fixture(scope="session")
def windows() -> Windows:
    """The synthetic window generator."""
    return residual_windows


@pytest.fixture(scope="session")
def training_set() -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray]:
    """280 training windows: 40 at each of the six training severities, 40 fault-free."""
    return training_data(np.random.default_rng(20240601))


@pytest.fixture(scope="session")
def fitted(
    training_set: tuple[np.ndarray, np.ndarray, list[str], np.ndarray],
) -> TwoLevelClassifier:
    """A TwoLevelClassifier fitted once per session on the training set (seed 0)."""
    pc, mr, valve, sev = training_set
    return TwoLevelClassifier(SEVERITIES, seed=0).fit({"pc": pc, "mr": mr}, valve, sev)
