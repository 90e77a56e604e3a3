"""Identification of alpha-canonical point models (Duyar & Merrill, eqs. 1-3).

:mod:`~ssme_detect.ident.alpha` holds the form (structure, model, conversions);
:mod:`~ssme_detect.ident.fit` identifies it from input-output data and selects the
observability indices.
"""

from .alpha import AlphaModel, AlphaStructure, random_alpha_model, similarity_transform
from .fit import (
    AlphaFit,
    IndexSelection,
    fit_alpha,
    identifiability_rank,
    output_jacobian,
    select_indices,
)

__all__ = [
    "AlphaFit",
    "AlphaModel",
    "AlphaStructure",
    "IndexSelection",
    "fit_alpha",
    "identifiability_rank",
    "output_jacobian",
    "random_alpha_model",
    "select_indices",
    "similarity_transform",
]
