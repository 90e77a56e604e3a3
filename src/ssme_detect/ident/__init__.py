"""Identification of alpha-canonical point models (Duyar & Merrill, eqs. 1-3).

:mod:`~ssme_detect.ident.alpha` holds the form (structure, model, conversions);
:mod:`~ssme_detect.ident.fit` identifies it from input-output data (with a stability
check); :mod:`~ssme_detect.ident.selection` chooses the observability indices.
"""

from ssme_detect.ident.alpha import (
    AlphaModel,
    AlphaStructure,
    random_alpha_model,
    similarity_transform,
)
from ssme_detect.ident.fit import (
    AlphaFit,
    UnstableModelWarning,
    fit_alpha,
    identifiability_rank,
    output_jacobian,
    spectral_radius,
)
from ssme_detect.ident.selection import IndexSelection, select_indices

__all__ = [
    "AlphaFit",
    "AlphaModel",
    "AlphaStructure",
    "IndexSelection",
    "UnstableModelWarning",
    "fit_alpha",
    "identifiability_rank",
    "output_jacobian",
    "random_alpha_model",
    "select_indices",
    "similarity_transform",
    "spectral_radius",
]
