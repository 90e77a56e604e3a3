r"""The linked quasilinear model: point-model parameters regressed on the operating point.

Duyar & Merrill identify linear point models at 25 operating points and link them into
one quasilinear model "valid within its full range of operation" by regressing the
point models' parameters on the parameters that determine the nominal operating
condition, the chamber pressure and the mixture ratio. Here every free parameter
:math:`\theta_k` of the alpha-canonical structure, and every trim value
:math:`y_0, u_0`, is a polynomial in the normalised schedule
:math:`s = ((P - P_c)/P_s,\ (M - M_c)/M_s)`:

.. math::  \theta_k(s) = \sum_{(a,b) \in T_k} \beta_{k,ab}\, s_1^a s_2^b,
           \qquad a + b \le d_\max,

with the terms :math:`T_k` of each quantity chosen by forward selection on the
leave-one-out prediction error (PRESS, exact from the hat matrix of the OLS fit,
statsmodels). The schedule is the *requested* Pc and MR (the reference), which a fault
does not contaminate.

A :class:`LinkedModel` evaluated at one operating point is an
:class:`~ssme_detect.ident.alpha.AlphaModel`; evaluated along a schedule it gives the
residual generators (:mod:`ssme_detect.residuals.generators`) their matrices at every sample.
A saved model is one artefact file (:mod:`ssme_detect.core.artefact`, suffix ``.sdm``): the
structure, names, sample interval and diagnostics as its JSON document, the coefficient
arrays as its tensors, every byte verified on loading.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import real_array
from ssme_detect.ident.alpha import AlphaModel, AlphaStructure
from ssme_detect.ident.fit import AlphaFit
from ssme_detect.residuals.schedule import ScheduledMatrices

__all__ = [
    "SCHEMA",
    "ExtrapolationWarning",
    "LinkedModel",
    "OperatingPoint",
    "link_point_models",
]

SCHEMA = "ssme-detect/linked-model/2"


class ExtrapolationWarning(UserWarning):
    """The linked model was evaluated outside the hull of its operating points."""


@dataclass(frozen=True)
class OperatingPoint:
    """An operating point: schedule values and the trim of inputs and outputs."""

    schedule: tuple[float, ...]
    u0: np.ndarray
    y0: np.ndarray


def _exponents(max_degree: int, basis: str = "total") -> np.ndarray:
    """Monomial exponents: total degree <= d ("total") or degree <= d in each ("tensor")."""
    if basis == "tensor":
        pairs = [(a, b) for a in range(max_degree + 1) for b in range(max_degree + 1)]
        return np.array(sorted(pairs, key=lambda e: (e[0] + e[1], -e[0])))
    return np.array([(a, d - a) for d in range(max_degree + 1) for a in range(d, -1, -1)])


def _features(s: np.ndarray, exps: np.ndarray) -> np.ndarray:
    return np.prod(s[..., None, :] ** exps, axis=-1)


def _press(x: np.ndarray, y: np.ndarray) -> float:
    """Leave-one-out prediction error sum of squares of the OLS fit of y on x."""
    import statsmodels.api as sm

    res = sm.OLS(y, x).fit()
    h = res.get_influence().hat_matrix_diag
    e = res.resid / np.maximum(1.0 - h, 1e-12)
    return float(np.sum(e * e))


def _select_terms(feats: np.ndarray, y: np.ndarray, max_terms: int) -> list[int]:
    """Forward selection of columns of ``feats`` (column 0 always in) on PRESS."""
    chosen = [0]
    best = _press(feats[:, chosen], y)
    remaining = list(range(1, feats.shape[1]))
    while remaining and len(chosen) < max_terms:
        scores = [(_press(feats[:, [*chosen, j]], y), j) for j in remaining]
        score, j = min(scores)
        if score >= best * (1.0 - 1e-9):
            break
        best = score
        chosen.append(j)
        remaining.remove(j)
    return sorted(chosen)


@dataclass(frozen=True, eq=False)
class LinkedModel:
    """Point-model parameters and trims as polynomials of the schedule.

    Attributes
    ----------
    structure
        The common alpha-canonical structure of the point models.
    dt
        Sample interval [s].
    schedule_names, input_names, output_names
        Names of the schedule variables, inputs and outputs.
    center, scale
        Normalisation of the schedule, :math:`s = (r - c)/s`.
    exponents
        ``(n_terms, n_schedule)`` exponents of the candidate monomials.
    coef
        ``(n_quantities, n_terms)`` coefficients (zero for unselected terms); quantities
        are the free parameters (``AlphaModel.params`` order), then ``y0``, then ``u0``.
    hull_lo, hull_hi
        Box of the operating points; evaluation outside it warns.
    diagnostics
        Per quantity: name, selected terms, R^2, adjusted R^2, LOO RMSE, residual std and
        the Jarque-Bera p-value of the residuals.
    """

    structure: AlphaStructure
    dt: float
    schedule_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    center: np.ndarray
    scale: np.ndarray
    exponents: np.ndarray
    coef: np.ndarray
    hull_lo: np.ndarray
    hull_hi: np.ndarray
    diagnostics: tuple[dict[str, Any], ...] = field(default=())

    # -- ScheduledModel interface -------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return self.structure.n

    @property
    def n_outputs(self) -> int:
        """Number of outputs ``p``."""
        return self.structure.p

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``m``."""
        return self.structure.m

    @property
    def needs_schedule(self) -> bool:
        """A linked model needs the schedule at every sample."""
        return True

    def quantities(self, r: np.ndarray) -> np.ndarray:
        """All regressed quantities at schedule values ``r`` ``(..., n_schedule)``."""
        r = np.asarray(r, dtype=np.float64)
        if r.shape[-1] != len(self.schedule_names):
            raise DataError(
                f"r must end with {len(self.schedule_names)} schedule values "
                f"({', '.join(self.schedule_names)}); got {describe(r)}"
            )
        tol = 1e-6 * (self.hull_hi - self.hull_lo)
        if np.any(r < self.hull_lo - tol) or np.any(r > self.hull_hi + tol):
            box = ", ".join(
                f"{n} in [{a:g}, {b:g}]"
                for n, a, b in zip(self.schedule_names, self.hull_lo, self.hull_hi, strict=True)
            )
            warnings.warn(
                f"linked model evaluated outside the hull of its operating points ({box}); "
                "it extrapolates",
                ExtrapolationWarning,
                stacklevel=3,
            )
        s = (r - self.center) / self.scale
        return _features(s, self.exponents) @ self.coef.T

    def scheduled(self, r: np.ndarray | None) -> ScheduledMatrices:
        """Matrices of the residual recursion at schedule values ``r``."""
        if r is None:
            raise DataError("a linked model needs the schedule r; got None")
        q = self.quantities(r)
        st = self.structure
        k_par = st.n_params
        h, k, b = st.unpack(q[..., :k_par])
        y0 = q[..., k_par : k_par + st.p]
        u0 = q[..., k_par + st.p :]
        l_mat = k @ h
        c = st.c_matrix(h)
        return ScheduledMatrices(st.a0, l_mat, b, c, y0, u0)

    def at(self, *schedule: float) -> AlphaModel:
        """The point model at one operating point, e.g. ``at(power_pct, mr)``."""
        r = real_array("schedule", schedule)
        if r.shape != (len(self.schedule_names),) or not bool(np.all(np.isfinite(r))):
            raise ConfigError(
                f"at() takes the {len(self.schedule_names)} schedule values "
                f"({', '.join(self.schedule_names)}) as finite numbers; got {describe(schedule)}"
            )
        q = self.quantities(r)
        st = self.structure
        k_par = st.n_params
        return AlphaModel.from_params(
            st, q[:k_par], dt=self.dt, y0=q[k_par : k_par + st.p], u0=q[k_par + st.p :]
        )

    # -- files ------------------------------------------------------------------------
    def _parts(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        doc = {
            "structure": {"indices": list(self.structure.indices), "n_inputs": self.structure.m},
            "dt": self.dt,
            "schedule_names": list(self.schedule_names),
            "input_names": list(self.input_names),
            "output_names": list(self.output_names),
            "diagnostics": list(self.diagnostics),
        }
        arrays = {
            "center": self.center,
            "scale": self.scale,
            "exponents": np.asarray(self.exponents, dtype=np.int64),
            "coef": self.coef,
            "hull_lo": self.hull_lo,
            "hull_hi": self.hull_hi,
        }
        return doc, arrays

    def to_bytes(self) -> bytes:
        """The model as the bytes of an artefact (what :meth:`save` writes)."""
        from ssme_detect.core.artefact import encode_artefact

        doc, arrays = self._parts()
        return encode_artefact(SCHEMA, doc, arrays)

    def save(self, path: str | Path) -> Path:
        """Write the model to one artefact file (suffix ``.sdm``), atomically.

        Returns
        -------
        Path
            The file written.
        """
        from ssme_detect.core.artefact import write_artefact

        doc, arrays = self._parts()
        return write_artefact(path, SCHEMA, doc, arrays)

    @classmethod
    def from_bytes(cls, blob: bytes, *, where: str = "linked model") -> LinkedModel:
        """The model in an artefact's bytes, verified (see :func:`load`)."""
        from ssme_detect.core.artefact import Fields, decode_artefact

        doc, arrays = decode_artefact(blob, SCHEMA, where=where)
        return cls._from_fields(Fields(doc, arrays, where))

    @classmethod
    def load(cls, path: str | Path) -> LinkedModel:
        """Read a model written by :meth:`save`.

        Every byte is verified against the file's SHA-256 before anything is parsed, and
        every field is checked; a file of the 0.1 two-file format is refused with a
        message that says how to re-create or convert it.

        Raises
        ------
        DataError
            For a missing, damaged, foreign or malformed file.
        """
        from ssme_detect.core.artefact import Fields, read_artefact

        doc, arrays = read_artefact(path, SCHEMA)
        return cls._from_fields(Fields(doc, arrays, repr(str(path))))

    @classmethod
    def _from_fields(cls, f: Any) -> LinkedModel:
        n_in = f.value("structure.n_inputs", int, lambda v: v >= 1, expected="an integer >= 1")
        raw = f.raw("structure.indices", list)
        if not raw or not all(isinstance(i, int) and not isinstance(i, bool) and 1 <= i <= 64
                              for i in raw):  # fmt: skip
            raise DataError(f"{f.where}: entry 'structure.indices' must be a list of integers "
                            f"in [1, 64]; got {describe(raw)}")  # fmt: skip
        try:
            st = AlphaStructure(tuple(raw), n_in)
        except ConfigError as exc:
            raise DataError(f"{f.where}: the structure is invalid: {exc}") from None
        diagnostics = f.raw("diagnostics", list)
        if not all(isinstance(d, dict) for d in diagnostics):
            raise DataError(f"{f.where}: entry 'diagnostics' must be a list of objects")
        k = len(f.strings("schedule_names"))
        model = cls(
            structure=st,
            dt=f.value("dt", float, lambda v: v > 0, expected="a sample interval > 0 s"),
            schedule_names=f.strings("schedule_names"),
            input_names=f.strings("input_names", st.m),
            output_names=f.strings("output_names", st.p),
            center=f.array("center", shape=(k,)),
            scale=f.array("scale", shape=(k,)),
            exponents=f.array("exponents", shape=(None, k), dtype="int64"),
            coef=f.array("coef", ndim=2),
            hull_lo=f.array("hull_lo", shape=(k,)),
            hull_hi=f.array("hull_hi", shape=(k,)),
            diagnostics=tuple(diagnostics),
        )
        try:
            model._validate()
        except DataError as exc:
            raise DataError(f"{f.where}: {exc}") from None
        if np.any(model.exponents < 0) or np.any(model.hull_hi < model.hull_lo):
            raise DataError(f"{f.where}: negative exponents or an empty hull")
        return model

    def _validate(self) -> None:
        st = self.structure
        n_q = st.n_params + st.p + st.m
        k = len(self.schedule_names)
        checks = [
            ("coef", self.coef.shape == (n_q, self.exponents.shape[0])),
            ("exponents", self.exponents.ndim == 2 and self.exponents.shape[1] == k),
            ("center", self.center.shape == (k,)),
            ("scale", self.scale.shape == (k,) and bool(np.all(self.scale > 0))),
            ("hull", self.hull_lo.shape == (k,) and self.hull_hi.shape == (k,)),
            ("names", len(self.input_names) == st.m and len(self.output_names) == st.p),
        ]
        for name, ok in checks:
            if not ok:
                raise DataError(f"linked model field {name!r} has the wrong shape or values")
        if not np.all(np.isfinite(self.coef)):
            raise DataError("linked model coefficients must be finite")


def link_point_models(
    points: Sequence[OperatingPoint],
    fits: Sequence[AlphaFit],
    *,
    schedule_names: tuple[str, ...] | None = None,
    input_names: tuple[str, ...] | None = None,
    output_names: tuple[str, ...] | None = None,
    max_degree: int = 3,
    basis: str = "total",
) -> LinkedModel:
    """Regress the point models' parameters and trims on the schedule.

    Parameters
    ----------
    points, fits
        The operating points and the point models identified there (same order); all
        fits must share one structure.
    schedule_names, input_names, output_names
        Names of the scheduling variables, inputs and outputs; ``s0, s1``, ``u0, u1, ...``
        and ``y0, y1, ...`` when not given (the SSME study names its own).
    max_degree
        Highest degree of the candidate monomials.
    basis
        ``"total"``: monomials of total degree at most ``max_degree``; ``"tensor"``:
        degree at most ``max_degree`` in each schedule variable. Either way the terms of
        each quantity are chosen by forward selection on PRESS, at most ``n_points - 3``.
    """
    if basis not in ("total", "tensor"):
        raise ConfigError(f"basis must be 'total' or 'tensor'; got {describe(basis)}")
    if len(points) != len(fits) or len(points) < 3:
        raise ConfigError(
            f"points and fits must have the same length >= 3; got {len(points)} and {len(fits)}"
        )
    st = fits[0].model.structure
    if any(f.model.structure != st for f in fits):
        raise ConfigError("all point models must share one alpha-canonical structure")
    r = np.array([pt.schedule for pt in points], dtype=np.float64)
    if schedule_names is None:
        schedule_names = tuple(f"s{i}" for i in range(r.shape[1]))
    if input_names is None:
        input_names = tuple(f"u{i}" for i in range(st.m))
    if output_names is None:
        output_names = tuple(f"y{i}" for i in range(st.p))
    if r.shape[1] != len(schedule_names):
        raise ConfigError(
            f"operating points have {r.shape[1]} schedule values but schedule_names has "
            f"{len(schedule_names)}"
        )
    lo, hi = r.min(axis=0), r.max(axis=0)
    center = 0.5 * (lo + hi)
    scale = np.where(hi > lo, 0.5 * (hi - lo), 1.0)
    exps = _exponents(max_degree, basis)
    feats = _features((r - center) / scale, exps)
    targets = np.array(
        [
            np.concatenate([f.model.params(), pt.y0, pt.u0])
            for pt, f in zip(points, fits, strict=True)
        ]
    )
    names = (
        [f"theta[{i}]" for i in range(st.n_params)]
        + [f"y0[{o}]" for o in output_names]
        + [f"u0[{u}]" for u in input_names]
    )
    coef = np.zeros((targets.shape[1], exps.shape[0]))
    diags = []
    import statsmodels.api as sm
    from statsmodels.stats.stattools import jarque_bera

    max_terms = max(1, len(points) - 3)
    for q in range(targets.shape[1]):
        y = targets[:, q]
        chosen = _select_terms(feats, y, max_terms)
        res = sm.OLS(y, feats[:, chosen]).fit()
        coef[q, chosen] = res.params
        press = _press(feats[:, chosen], y)
        jb_p = float(jarque_bera(res.resid)[1]) if np.std(res.resid) > 0 else math.nan
        sst = float(np.sum((y - y.mean()) ** 2))
        diags.append(
            {
                "name": names[q],
                "terms": [exps[j].tolist() for j in chosen],
                "r2": float(res.rsquared) if sst > 0 else 1.0,
                "adj_r2": float(res.rsquared_adj) if sst > 0 else 1.0,
                "loo_rmse": math.sqrt(press / len(y)),
                "resid_std": float(np.std(res.resid)),
                "value_std": float(np.std(y)),
                "jarque_bera_p": jb_p,
            }
        )
    model = LinkedModel(
        structure=st,
        dt=fits[0].model.dt,
        schedule_names=schedule_names,
        input_names=input_names,
        output_names=output_names,
        center=center,
        scale=scale,
        exponents=exps,
        coef=coef,
        hull_lo=lo,
        hull_hi=hi,
        diagnostics=tuple(diags),
    )
    model._validate()
    return model
