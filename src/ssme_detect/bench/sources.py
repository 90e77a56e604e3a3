r"""The residual sources every benchmarked test runs on.

For each run (:class:`~ssme_detect.bench.runs.RunArrays`):

``dy1``, ``dy2``
    The paper's residuals, eqs. (11) and (12), of the linked model.
``kalman``
    Innovations of the scheduled Kalman filter on the linked model (gains from
    filterpy, :class:`~ssme_detect.detect.kalman_scheduled.ScheduledKalman`), with the
    sensor noise as :math:`R` and :math:`Q = qI`, :math:`q` chosen by maximum likelihood
    on fault-free runs (:func:`fit_kalman`).
``static``
    Each output minus its trim value at the requested operating point,
    :math:`y - y_0(r)`: what redline limits watch.
``cmdpos``
    Valve command minus measured position, per valve (the real engine measures valve
    positions).
``dy2c``
    ``dy2`` less the model's error predicted from the request's moves over the last
    :data:`REQUEST_MEMORY_S` (:class:`~ssme_detect.detect.request_error.RequestErrorModel`),
    then whitened by the bias and covariance of its own cell of the operating
    condition (:class:`~ssme_detect.detect.conditional.ConditionalStats`): the requested
    power in 5 % bins and whether it fell, held or rose over the last
    :data:`RATE_MEMORY_S` (:data:`CONDITION_EDGES`), learnt on the fault-free design
    runs. Where the model fits (the steady holds) the tests see the sensor noise alone;
    in the transients they see what the prediction leaves of the model's error as noise.
``dy2b``
    ``dy2c`` with the valve commands and each sample's whitening :math:`L_k^{-1}` beside
    it: what the binding test reads (:func:`~ssme_detect.bench.binding.binding_source`).
``oracle``
    The measurement minus the noise-free fault-free trajectory, :math:`y - y^{nom}`:
    exactly the fault's effect plus white sensor noise. Only the oracle may use it.

Samples before ``burn_in_s`` are NaN (left out of every test).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.bench.binding import binding_source, grid_index
from ssme_detect.bench.runs import RunArrays
from ssme_detect.core.errors import ConfigError
from ssme_detect.detect.conditional import ConditionalStats, condition_features
from ssme_detect.detect.kalman_scheduled import ScheduledKalman
from ssme_detect.detect.request_error import RequestErrorModel
from ssme_detect.engine.plant import PAPER_OUTPUTS
from ssme_detect.engine.sensors import DEFAULT_NOISE
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.residuals.generators import StateSpaceModel, StateVariableFilter

__all__ = [
    "BINDING_GRID_STEPS",
    "CONDITION_EDGES",
    "KALMAN_Q_GRID",
    "MODEL_SOURCES",
    "RATE_MEMORY_S",
    "REQUEST_MEMORY_S",
    "SourceModels",
    "conditions",
    "fit_conditional",
    "fit_kalman",
    "fit_request_error",
    "pilot_residuals",
    "residual_sources",
]

#: The residual sources the model-based tests run on.
MODEL_SOURCES: tuple[str, ...] = ("dy1", "dy2", "kalman", "dy2c")
#: Cells of ``dy2c``: edges of the requested power [%], MR, and their rates [per s].
CONDITION_EDGES: tuple[tuple[float, ...], ...] = (
    (70.0, 75.0, 80.0, 85.0, 90.0, 95.0, 100.0, 105.0),
    (),
    (-0.5, 0.5),
    (),
)
#: Window of the schedule's rate in the cells of ``dy2c`` [s].
RATE_MEMORY_S = 1.0
#: Memory of the request-driven prediction of the model's error in ``dy2c`` [s].
REQUEST_MEMORY_S = 2.0
#: Steps of the grid of operating points the binding test's signatures are taken at
#: (requested power [%], MR), over the linked model's operating range.
BINDING_GRID_STEPS: tuple[float, float] = (3.0, 0.25)
#: Candidate process-noise levels :math:`q` of the Kalman filter.
KALMAN_Q_GRID: tuple[float, ...] = (1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1)


@dataclass(frozen=True, eq=False)
class SourceModels:
    """The linked model, the Kalman filter, and the request-driven error prediction and
    conditional statistics of ``dy2`` the sources are computed with (without
    ``conditional`` there is no ``dy2c``; without ``request_error`` ``dy2c`` whitens
    ``dy2`` itself)."""

    linked: LinkedModel
    kalman: ScheduledKalman
    conditional: ConditionalStats | None = None
    request_error: RequestErrorModel | None = None


def conditions(sched: np.ndarray, dt: float) -> np.ndarray:
    """The condition vector of ``dy2c``'s cells (schedule and its rate)."""
    return condition_features(sched, dt, RATE_MEMORY_S)


def pilot_residuals(
    linked: LinkedModel, runs: Sequence[RunArrays], dt: float, burn_in_s: float
) -> list[np.ndarray]:
    """``dy2`` of each of ``runs`` ``(n_runs, n_samples, 4)``, NaN over the burn-in: what
    :func:`fit_request_error` and :func:`fit_conditional` read (compute it once for both)."""
    gen = StateSpaceModel(linked)
    k = round(burn_in_s / dt)
    out = []
    for run in runs:
        r = gen.run(run.u, run.y, run.sched).residual
        r[:, :k] = np.nan
        out.append(r)
    return out


def _residuals_of(
    linked: LinkedModel,
    runs: Sequence[RunArrays],
    dt: float,
    burn_in_s: float,
    dy2: Sequence[np.ndarray] | None,
) -> Sequence[np.ndarray]:
    if dy2 is None:
        return pilot_residuals(linked, runs, dt, burn_in_s)
    if len(dy2) != len(runs) or any(
        r.shape != run.y.shape for r, run in zip(dy2, runs, strict=True)
    ):
        raise ConfigError("dy2 must hold one residual per run, of its outputs' shape")
    return dy2


def fit_request_error(
    linked: LinkedModel,
    runs: Sequence[RunArrays],
    dt: float,
    burn_in_s: float,
    *,
    dy2: Sequence[np.ndarray] | None = None,
) -> RequestErrorModel:
    """The request-driven prediction of ``dy2`` on fault-free ``runs`` (after the burn-in);
    ``dy2`` is their :func:`pilot_residuals` if already computed."""
    res = _residuals_of(linked, runs, dt, burn_in_s, dy2)
    return RequestErrorModel(REQUEST_MEMORY_S).fit(list(res), [run.sched for run in runs], dt)


def fit_conditional(
    linked: LinkedModel,
    runs: Sequence[RunArrays],
    dt: float,
    burn_in_s: float,
    request_error: RequestErrorModel | None = None,
    *,
    dy2: Sequence[np.ndarray] | None = None,
) -> ConditionalStats:
    """The cells' bias and covariance of ``dy2`` (less ``request_error``'s prediction) on
    fault-free ``runs``; ``dy2`` is their :func:`pilot_residuals` if already computed."""
    stats = ConditionalStats(CONDITION_EDGES, min_samples=200)
    res = []
    cond = []
    for run, r in zip(runs, _residuals_of(linked, runs, dt, burn_in_s, dy2), strict=True):
        if request_error is not None:
            r = r - request_error.predict(run.sched, dt)
        res.append(r.reshape(-1, r.shape[-1]))
        c = np.broadcast_to(conditions(run.sched, dt), (*r.shape[:2], 2 * run.sched.shape[-1]))
        cond.append(c.reshape(-1, c.shape[-1]))
    return stats.fit(np.concatenate(res)[None], np.concatenate(cond)[None])


def _noise_cov(level: float) -> np.ndarray:
    return np.array([(DEFAULT_NOISE[c] * level) ** 2 for c in PAPER_OUTPUTS])


def fit_kalman(
    linked: LinkedModel,
    runs: Sequence[RunArrays],
    noise_level: float,
    *,
    skip: int = 10,
    grid: Sequence[float] = KALMAN_Q_GRID,
) -> tuple[ScheduledKalman, float]:
    r"""The Kalman filter whose :math:`q` maximises the innovations' likelihood.

    Minimises the mean Gaussian negative log-likelihood
    :math:`\overline{\log\det S_k + \gamma_k^\top S_k^{-1}\gamma_k}` over ``grid``,
    on fault-free ``runs`` (samples from ``skip`` on).
    """
    if not grid or not runs:
        raise ConfigError(
            f"fit_kalman needs candidate levels and fault-free runs; got {len(grid)} and "
            f"{len(runs)}"
        )
    r_cov = _noise_cov(noise_level)
    best: tuple[float, float] | None = None
    for q in grid:
        kf = ScheduledKalman(linked, q, r_cov)
        total, count = 0.0, 0
        for run in runs:
            res = kf.run(run.u, run.y, run.sched)
            g = res.innovations[:, skip:]
            s = res.covariance[0, skip:]
            s_inv = np.linalg.inv(s)
            quad = np.einsum("rkp,kpq,rkq->rk", g, s_inv, g)
            total += float(quad.sum() + np.linalg.slogdet(s)[1].sum() * g.shape[0])
            count += quad.size
        nll = total / max(count, 1)
        if best is None or nll < best[0]:
            best = (nll, float(q))
    if best is None:  # unreachable: the grid is not empty
        raise ConfigError("fit_kalman found no candidate level")
    return ScheduledKalman(linked, best[1], r_cov), best[1]


def _whitening(stats: ConditionalStats, condition: np.ndarray) -> np.ndarray:
    """Each sample's :math:`L_{c(k)}^{-1}` ``(..., p, p)`` (NaN outside every cell)."""
    inv = np.linalg.inv(stats.chol_)
    cell = stats.cells(condition)
    out = inv[np.maximum(cell, 0)]
    out[cell < 0] = np.nan
    return out


def residual_sources(
    runs: RunArrays, models: SourceModels, dt: float, burn_in_s: float
) -> dict[str, np.ndarray]:
    """Every source ``(R, N, channels)`` of ``runs`` (see the module notes)."""
    lm = models.linked
    dy1 = StateVariableFilter(lm).run(runs.u, runs.y, runs.sched).residual
    dy2 = StateSpaceModel(lm).run(runs.u, runs.y, runs.sched).residual
    kal = models.kalman.run(runs.u, runs.y, runs.sched).innovations
    y0 = lm.scheduled(runs.sched[0]).y0
    corrected = (
        dy2 if models.request_error is None else dy2 - models.request_error.predict(runs.sched, dt)
    )
    out = {"dy1": dy1, "dy2": dy2, "kalman": kal}
    if models.conditional is not None:
        cond = conditions(runs.sched, dt)
        out["dy2c"] = models.conditional.transform(corrected, cond)
        point = grid_index(runs.sched, lm.hull_lo, lm.hull_hi, np.asarray(BINDING_GRID_STEPS))
        white = _whitening(models.conditional, cond)
        out["dy2b"] = binding_source(out["dy2c"], runs.u, white, point)
    out |= {
        "static": runs.y - y0[None],
        "cmdpos": runs.u - runs.pos,
        "oracle": runs.y - runs.y_nominal[None],
    }
    k = round(burn_in_s / dt)
    for v in out.values():
        v[:, :k] = np.nan
    return out
