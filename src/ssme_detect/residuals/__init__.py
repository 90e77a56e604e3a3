"""Residual generators (Duyar & Merrill, eqs. 4-12), their schedule type and kernels.

- :mod:`~ssme_detect.residuals.schedule`: :class:`ScheduledMatrices`, the matrices of an
  alpha-canonical recursion, possibly along a schedule: what a generator consumes and what an
  identified model (:mod:`ssme_detect.ident`) or a user's own model provides.
- :mod:`~ssme_detect.residuals.generators`: :class:`StateVariableFilter` (eqs. 7-8, residual
  :math:`\\delta y_1`) and :class:`StateSpaceModel` (eqs. 9-10, residual :math:`\\delta y_2`),
  batch and streaming.
- :mod:`~ssme_detect.residuals.kernels`: their compiled step, shared by batch and streaming.
- :mod:`~ssme_detect.residuals.pca`: :class:`PCAResidual`, the process-monitoring residuals
  of a plant without a model (whitened PCA scores and residual-subspace coordinates);
  :mod:`~ssme_detect.residuals.pls`: :class:`PLSResidual`, the whitened prediction errors of
  a partial-least-squares regression of outputs on inputs.
"""

from ssme_detect.residuals.generators import (
    ResidualGenerator,
    ResidualResult,
    ScheduledModel,
    StateSpaceModel,
    StateVariableFilter,
)
from ssme_detect.residuals.pca import PCAResidual
from ssme_detect.residuals.pls import PLSResidual
from ssme_detect.residuals.schedule import ScheduledMatrices

__all__ = [
    "PCAResidual",
    "PLSResidual",
    "ResidualGenerator",
    "ResidualResult",
    "ScheduledMatrices",
    "ScheduledModel",
    "StateSpaceModel",
    "StateVariableFilter",
]
