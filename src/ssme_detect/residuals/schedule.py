"""The matrices of an alpha-canonical recursion, possibly evaluated along a schedule.

Shared by the models that produce them (:mod:`~ssme_detect.ident.alpha`,
:mod:`~ssme_detect.ident.linked`) and the residual generators that consume them
(:mod:`ssme_detect.residuals.generators`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ScheduledMatrices"]


@dataclass(frozen=True)
class ScheduledMatrices:
    """Matrices of a (possibly scheduled) alpha-canonical model.

    Leading axes are broadcast: ``gain`` (the deadbeat gain :math:`L = KH`) is
    ``(..., n, p)``, ``b`` ``(..., n, m)``, ``c`` ``(..., p, n)``, ``y0`` ``(..., p)`` and
    ``u0`` ``(..., m)``; ``a0`` is ``(n, n)``.
    """

    a0: np.ndarray
    gain: np.ndarray
    b: np.ndarray
    c: np.ndarray
    y0: np.ndarray
    u0: np.ndarray
