r"""A plant's identified model: an alpha-canonical model with its channel names, one file.

:func:`identify_records` fits an :class:`~ssme_detect.ident.alpha.AlphaModel` (eqs. 1-3) to
a user's records about their mean operating point :math:`(\bar u, \bar y)`: the indices are
chosen by :func:`~ssme_detect.ident.selection.select_indices` unless given, the fit is kept
stable (``stability="constrain"``, the smallest ridge with :math:`\rho(A) < 1`), and the
one-step NRMSE of the deadbeat filter (eqs. 7-8) on every output is reported. Without inputs
the model is a time series: its deadbeat filter is the one-step predictor of the outputs.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.artefact import Fields, read_artefact, write_artefact
from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.ident.alpha import AlphaModel, AlphaStructure
from ssme_detect.ident.fit import AlphaFit, fit_alpha
from ssme_detect.ident.selection import select_indices
from ssme_detect.residuals.generators import StateSpaceModel, StateVariableFilter
from ssme_detect.workflow.records import Records

__all__ = ["RESIDUALS", "SCHEMA", "PlantModel", "identify_records", "load_plant_model"]

SCHEMA = "ssme-detect/plant-model/1"
RESIDUALS = ("filter", "model")


@dataclass(frozen=True, eq=False)
class PlantModel:
    """An identified model of a plant with the names of its channels.

    Attributes
    ----------
    model
        The alpha-canonical model (operating point included, ``dt`` the records').
    inputs, outputs
        Channel names, in the model's order.
    nrmse
        ``(p,)`` one-step NRMSE of the deadbeat filter on the identification records.
    spectral_radius, ridge
        Of the fit (:class:`~ssme_detect.ident.fit.AlphaFit`).
    search
        How the indices were chosen (``"given"``, ``"exhaustive"``, ``"greedy"``).
    """

    model: AlphaModel
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    nrmse: np.ndarray
    spectral_radius: float
    ridge: float
    search: str

    @property
    def dt(self) -> float:
        """Sample interval [s]."""
        return float(self.model.dt)

    def residuals(self, records: Records, kind: str = "filter") -> np.ndarray:
        r"""Residuals of every run ``(R, N, p)``: :math:`\delta y_1` of the deadbeat filter
        (``"filter"``, eq. 11) or :math:`\delta y_2` of the free-running model
        (``"model"``, eq. 12); NaN before :math:`\mu` (the filter's start-up) and where
        an output is missing."""
        if kind not in RESIDUALS:
            raise ConfigError(f"residual must be 'filter' or 'model'; got {kind!r}")
        gen = StateVariableFilter(self.model) if kind == "filter" else StateSpaceModel(self.model)
        y = records.y
        missing = np.isnan(y).any(axis=2)
        filled = np.where(np.isnan(y), self.model.operating_point[0], y)
        res = gen.run(records.u, filled).residual
        res[missing] = np.nan
        res[:, : self.model.structure.mu] = np.nan
        return res

    def to_document(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The artefact's document and arrays."""
        m = self.model
        doc = {
            "indices": list(m.structure.indices),
            "dt": m.dt,
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "spectral_radius": self.spectral_radius,
            "ridge": self.ridge,
            "search": self.search,
        }
        y0, u0 = m.operating_point
        arrays = {"k": m.k, "h": m.h, "b": m.b, "y0": y0, "u0": u0, "nrmse": self.nrmse}
        return doc, arrays

    def save(self, path: str | Path) -> Path:
        """Write the model to one artefact file (suffix ``.sdm``), atomically."""
        doc, arrays = self.to_document()
        return write_artefact(
            path, SCHEMA, doc, {k: np.asarray(v, np.float64) for k, v in arrays.items()}
        )

    def fingerprint(self) -> str:
        """SHA-256 (16 hex) of the model's content: what a calibrated detector is tied to."""
        doc, arrays = self.to_document()
        h = hashlib.sha256(repr(sorted(doc.items())).encode())
        for key in sorted(arrays):
            h.update(key.encode() + np.ascontiguousarray(arrays[key], np.float64).tobytes())
        return h.hexdigest()[:16]


def load_plant_model(path: str | Path, *, name: str = "--model") -> PlantModel:
    """Read a model written by :meth:`PlantModel.save`; DataError on anything amiss."""
    doc, arrays = read_artefact(path, SCHEMA, name=name)
    f = Fields(doc, arrays, repr(str(path)))
    inputs = tuple(f.raw("inputs", list))
    outputs = tuple(f.raw("outputs", list))
    indices = tuple(f.raw("indices", list))
    try:
        st = AlphaStructure(indices, len(inputs))
        n, p, m = st.n, st.p, st.m
        model = AlphaModel(
            st,
            f.array("k", shape=(n, p)),
            f.array("h", shape=(p, p)),
            f.array("b", shape=(n, m)),
            dt=f.value("dt", float),
            y0=f.array("y0", shape=(p,)),
            u0=f.array("u0", shape=(m,)),
        )
    except ConfigError as exc:
        raise DataError(f"{name}: {str(path)!r} holds an invalid model: {exc}") from None
    if len(outputs) != p:
        raise DataError(f"{name}: {str(path)!r} names {len(outputs)} outputs for a model of {p}")
    return PlantModel(
        model,
        tuple(str(v) for v in inputs),
        tuple(str(v) for v in outputs),
        f.array("nrmse", shape=(p,)),
        f.value("spectral_radius", float),
        f.value("ridge", float),
        f.value("search", str),
    )


def _usable(records: Records) -> tuple[np.ndarray, np.ndarray]:
    """The records cut to their common valid length (fits need complete rows)."""
    ok = ~np.isnan(records.y).any(axis=2)
    n = int(min(np.argmin(np.concatenate([row, [False]])) for row in ok))
    if n < 10:
        raise DataError(
            "--data: the identification records need complete outputs from their start; a run "
            f"has a missing output after {n} samples"
        )
    return records.u[:, :n], records.y[:, :n]


def identify_records(
    records: Records,
    *,
    indices: tuple[int, ...] | None = None,
    max_index: int = 3,
    stability: str = "constrain",
) -> PlantModel:
    """Identify a :class:`PlantModel` from ``records`` (module notes).

    Parameters
    ----------
    records
        Identification runs (:func:`~ssme_detect.workflow.records.read_records`).
    indices
        Observability indices, one per output; chosen from the data when ``None``.
    max_index
        Largest index the selection considers.
    stability
        As :func:`~ssme_detect.ident.fit.fit_alpha` (``"constrain"`` by default here: a
        monitoring model must run free without diverging).
    """
    u, y = _usable(records)
    y0 = y.reshape(-1, y.shape[2]).mean(axis=0)
    u0 = u.reshape(-1, u.shape[2]).mean(axis=0) if u.shape[2] else np.zeros(0)
    if indices is None:
        sel = select_indices(
            u, y, max_index=max_index, dt=records.dt, y0=y0, u0=u0, stability="ignore"
        )
        chosen, search = sel.best, sel.search
    else:
        if len(indices) != y.shape[2]:
            raise ConfigError(
                f"--indices must give one index per output ({y.shape[2]}); got {len(indices)}"
            )
        chosen, search = tuple(indices), "given"
    fit: AlphaFit = fit_alpha(u, y, chosen, dt=records.dt, y0=y0, u0=u0, stability=stability)
    model = fit.model
    res = StateVariableFilter(model).run(u, y).residual[:, model.structure.mu :]
    ref = y[:, model.structure.mu :]
    rms = np.sqrt(np.mean(res.reshape(-1, res.shape[2]) ** 2, axis=0))
    sd = np.std(ref.reshape(-1, ref.shape[2]), axis=0)
    nrmse = rms / np.where(sd > 0, sd, 1.0)
    return PlantModel(
        model,
        records.inputs,
        records.outputs,
        nrmse,
        float(fit.spectral_radius),
        float(fit.ridge),
        search,
    )
