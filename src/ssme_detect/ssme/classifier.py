"""The paper's two-level classifier: Pc and MR residual windows, the two stuck valves.

Duyar & Merrill (1992), Fig. 5, train the generic
:class:`~ssme_detect.classify.TwoLevelClassifier` on two residual channels, chamber
pressure (``"pc"``) and mixture ratio (``"mr"``), 200 samples (8 s at 0.04 s) each, and
two faults, the oxidizer and fuel preburner oxidizer valves stuck (``"opov"``,
``"fpov"``) at three angles each (:data:`PAPER_SEVERITIES`, degrees).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ssme_detect.classify import TwoLevelClassifier

__all__ = [
    "PAPER_CHANNELS",
    "PAPER_SEVERITIES",
    "PAPER_VALVES",
    "paper_classifier",
    "paper_windows",
]

#: The residual channels of the paper's networks, in input order.
PAPER_CHANNELS: tuple[str, str] = ("pc", "mr")
#: The stuck valves, in the order of the classifier-level outputs.
PAPER_VALVES: tuple[str, str] = ("opov", "fpov")
#: Training severities (stuck angles, deg) of each valve (the paper, section on network training).
PAPER_SEVERITIES: dict[str, tuple[float, ...]] = {
    "opov": (45.0, 47.0, 50.0),
    "fpov": (53.0, 57.0, 59.5),
}


def paper_classifier(**params: Any) -> TwoLevelClassifier:
    """An unfitted :class:`TwoLevelClassifier` laid out as the paper's (``params`` added)."""
    return TwoLevelClassifier(
        {v: PAPER_SEVERITIES[v] for v in PAPER_VALVES}, channels=PAPER_CHANNELS, **params
    )


def paper_windows(pc: np.ndarray, mr: np.ndarray) -> dict[str, np.ndarray]:
    """Pc and MR residual windows as the mapping the classifier reads."""
    return {"pc": pc, "mr": mr}
