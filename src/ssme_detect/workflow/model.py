r"""A plant's identified model: an alpha-canonical model with its channel names, one file.

:func:`identify_records` fits an :class:`~ssme_detect.ident.alpha.AlphaModel` (eqs. 1-3) to
a user's records about their mean operating point :math:`(\bar u, \bar y)`: the indices are
chosen by :func:`~ssme_detect.ident.selection.select_indices` unless given, the fit is kept
stable (``stability="constrain"``, the smallest ridge with :math:`\rho(A) < 1`), and the
one-step NRMSE of the deadbeat filter (eqs. 7-8) on every output is reported. Without inputs
the model is a time series: its deadbeat filter is the one-step predictor of the outputs.
:func:`identify_plant` runs the experiments on any :class:`~ssme_detect.core.plant.Plant`
itself (PRBS about an operating input) and identifies from them.

A :class:`PlantModel` is itself a :class:`~ssme_detect.core.plant.Plant`: its ``simulate``
runs the free-running state-space model (eqs. 9-10) from the steady state of the first input,

.. math::

    x_0 = (I - A)^{-1} B\,(u_0 - \bar u), \qquad x_{k+1} = A x_k + B (u_k - \bar u),
    \qquad y_k = \bar y + C x_k,

so the gap tool can re-run it (``ssme-detect gap --model plant:FILE``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.artefact import Fields, read_artefact, write_artefact
from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.core.plant import Plant
from ssme_detect.ident.alpha import AlphaModel, AlphaStructure
from ssme_detect.ident.fit import AlphaFit, fit_alpha
from ssme_detect.ident.selection import select_indices
from ssme_detect.residuals.generators import StateSpaceModel, StateVariableFilter
from ssme_detect.workflow.records import Records, data_interval, read_records

__all__ = [
    "RESIDUALS",
    "SCHEMA",
    "PlantModel",
    "identify_plant",
    "identify_records",
    "load_plant_model",
]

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

    # -- the Plant protocol ---------------------------------------------------------
    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the input channels (the records' columns)."""
        return self.inputs

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the output channels (the records' columns)."""
        return self.outputs

    @property
    def input_units(self) -> tuple[str, ...]:
        """Units of the inputs: those of the records, which the model does not record ("")."""
        return ("",) * len(self.inputs)

    @property
    def output_units(self) -> tuple[str, ...]:
        """Units of the outputs: those of the records ("")."""
        return ("",) * len(self.outputs)

    def simulate(
        self, u: np.ndarray, *, rng: np.random.Generator | int | None = None
    ) -> np.ndarray:
        """The model's outputs for inputs ``u`` ``(N, m)`` or ``(R, N, m)``, from the steady
        state of ``u[0]`` (module notes); noise-free, so ``rng`` is not used. A time-series
        model (no inputs) answers its mean output :math:`\bar y` at every sample: the
        prediction of its outputs from no inputs."""
        del rng
        arr = np.asarray(u, dtype=np.float64)
        single = arr.ndim == 2
        batch = arr[None] if single else arr
        m = len(self.inputs)
        if batch.ndim != 3 or batch.shape[2] != m or batch.shape[1] < 1:
            raise DataError(
                f"u must be inputs (n_samples, {m}) or (n_runs, n_samples, {m}); got shape "
                f"{arr.shape}"
            )
        if not np.isfinite(batch).all():
            raise DataError("u must be finite (no NaN or inf)")
        mod = self.model
        u0 = mod.operating_point[1]
        a, b, c = mod.a, mod.b, mod.c
        rho = float(np.max(np.abs(np.linalg.eigvals(a)))) if a.size else 0.0
        if rho >= 1.0 - 1e-9:
            raise DataError(
                f"this model is not stable (spectral radius {rho:.6g}): it has no steady state "
                "to start from; identify it with stability='constrain'"
            )
        if m:
            x = np.linalg.solve(np.eye(a.shape[0]) - a, b @ (batch[:, 0] - u0).T).T
        else:
            x = np.zeros((batch.shape[0], a.shape[0]))
        out = StateSpaceModel(mod).run(batch, np.zeros((*batch.shape[:2], len(self.outputs))))
        y = out.prediction.copy()
        # superposition: add the free response C A^k x_0 of the steady initial state
        scale = float(np.abs(x).max(initial=0.0))
        for k in range(batch.shape[1]):
            if float(np.abs(x).max(initial=0.0)) <= 1e-15 * scale:
                break
            y[:, k] += x @ c.T
            x = x @ a.T
        return y[0] if single else y

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        r"""``(A, B, C, u_bar, y_bar)`` of the free-running model (module notes):
        :math:`x_{k+1} = A x_k + B (u_k - \bar u)`, :math:`y_k = \bar y + C x_k`. The gap
        tool's feedback effects run through it (:mod:`~ssme_detect.gap.feedback`)."""
        mod = self.model
        y_bar, u_bar = mod.operating_point
        return (np.array(mod.a), np.array(mod.b), np.array(mod.c), np.array(u_bar, float),
                np.array(y_bar, float))  # fmt: skip

    def read_records(
        self, path: str | Path, *, time_column: str = "t_s", dt: float | None = None
    ) -> Records:
        """The model's channels from the runs under ``path``: the data's own interval must
        be the model's (within 0.1 %), or ``dt`` given to resample onto it on purpose."""
        if dt is None:
            own = data_interval(path, time_column)
            if abs(own - self.dt) > 1e-3 * self.dt:
                raise DataError(
                    f"--data: the records are sampled every {own:g} s and the model every "
                    f"{self.dt:g} s; give --dt {self.dt:g} to resample them onto the model's "
                    "interval"
                )
            dt = self.dt
        return read_records(
            path, inputs=self.inputs, outputs=self.outputs, time_column=time_column, dt=dt
        )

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
    operating_point: tuple[np.ndarray, np.ndarray] | None = None,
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
    operating_point
        ``(y0, u0)`` the model is linearised about; the records' means by default (a
        record that starts away from steady state biases them a little).
    """
    u, y = _usable(records)
    if operating_point is None:
        y0 = y.reshape(-1, y.shape[2]).mean(axis=0)
        u0 = u.reshape(-1, u.shape[2]).mean(axis=0) if u.shape[2] else np.zeros(0)
    else:
        y0 = np.asarray(operating_point[0], dtype=np.float64).reshape(-1)
        u0 = np.asarray(operating_point[1], dtype=np.float64).reshape(-1)
        if y0.shape != (y.shape[2],) or u0.shape != (u.shape[2],):
            raise ConfigError(
                f"operating_point must be (y0 of {y.shape[2]} outputs, u0 of {u.shape[2]} "
                f"inputs); got shapes {y0.shape} and {u0.shape}"
            )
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


def identify_plant(
    plant: Plant,
    u0: Sequence[float] | np.ndarray,
    amplitude: Sequence[float] | np.ndarray | float,
    *,
    n_samples: int = 2000,
    n_runs: int = 3,
    indices: tuple[int, ...] | None = None,
    max_index: int = 3,
    max_hold: int = 4,
    seed: int = 0,
) -> PlantModel:
    r"""Identify a :class:`PlantModel` of any :class:`~ssme_detect.core.plant.Plant` by
    experiment: random-hold PRBS about the operating input ``u0``
    (:func:`~ssme_detect.ident.excitation.prbs`, levels :math:`u_0 \pm a`, after 10 samples
    at :math:`u_0`), run through ``plant.simulate``, then :func:`identify_records` about
    :math:`(y_0, u_0)`, :math:`y_0` the output over those first 10 samples (a plant starts
    from the steady state of its first input).

    Parameters
    ----------
    plant
        The process (the SSME's :class:`~ssme_detect.engine.plant.SSMEPlant`, a user's own).
    u0
        Operating input, one value per input.
    amplitude
        PRBS level :math:`a` about ``u0`` (one per input, or one for all).
    n_samples, n_runs
        Length and number of the experiments.
    indices, max_index
        As :func:`identify_records`.
    max_hold
        Longest hold of a PRBS level [samples]: longer holds excite lower frequencies.
    seed
        Of the excitation and of the plant's own randomness.
    """
    from ssme_detect.core.errors import describe
    from ssme_detect.ident.excitation import prbs

    if not isinstance(plant, Plant):
        raise ConfigError(f"plant must implement the Plant protocol; got {describe(plant)}")
    m = len(plant.input_names)
    base = np.asarray(u0, dtype=np.float64).reshape(-1)
    if base.shape != (m,) or not np.all(np.isfinite(base)):
        raise ConfigError(
            f"u0 must give {m} finite inputs ({', '.join(plant.input_names)}); got {describe(u0)}"
        )
    amp = np.broadcast_to(np.asarray(amplitude, dtype=np.float64), (m,))
    if not np.all(np.isfinite(amp) & (amp > 0)):
        raise ConfigError(
            f"amplitude must be finite and > 0 for every input; got {describe(amplitude)}"
        )
    rng = np.random.default_rng(seed)
    lead_in = 10  # samples at u0 before the PRBS: the plant rests at its steady state there
    u = np.stack(
        [
            base + prbs(n_samples, m, amp, max_hold=max_hold, lead_in=lead_in, rng=rng)
            for _ in range(n_runs)
        ]
    )
    y = np.asarray(plant.simulate(u, rng=rng), dtype=np.float64)
    y0 = y[:, :lead_in].reshape(-1, y.shape[2]).mean(axis=0)  # the steady output at u0
    records = Records(
        names=tuple(f"experiment{k}" for k in range(n_runs)),
        u=u,
        y=y,
        inputs=tuple(plant.input_names),
        outputs=tuple(plant.output_names),
        dt=float(plant.dt),
        lengths=(n_samples,) * n_runs,
    )
    return identify_records(
        records, indices=indices, max_index=max_index, operating_point=(y0, base)
    )
