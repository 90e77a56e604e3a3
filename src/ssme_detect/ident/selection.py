r"""Choosing the observability indices of an alpha-canonical model from data.

A candidate index tuple :math:`(\mu_1, \dots, \mu_p)` is scored by an information criterion
or a hold-out test (:func:`select_indices`). With a few outputs every tuple with entries
``1..max_index`` is scored (``max_index**p`` of them: 81 for the SSME's four outputs); with
tens of outputs that enumeration is out of reach (:math:`3^{22} \approx 3 \cdot 10^{10}`), and a
greedy forward search takes its place: from all ones, raise the one index whose increase
lowers the score most, until none does. The search scores at most
:math:`p\,(\text{max\_index} - 1)` tuples per step and :math:`p^2 (\text{max\_index} - 1)^2`
in all.

A tuple is admissible when every output's regression has at least ``min_rows`` rows per
regressor (10 by default). The regressions are solved one output at a time, so this is
the count that decides whether a fit is determined, not the total number of parameters of
the model, which grows with :math:`p^2` and rejects even all-ones tuples of a plant with
twenty outputs on any record of practical length.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.ident.alpha import AlphaModel, AlphaStructure
from ssme_detect.ident.fit import AlphaFit, _prepare, _structure, fit_alpha, regression_widths

__all__ = ["EXHAUSTIVE_LIMIT", "SEARCHES", "IndexSelection", "select_indices"]

HOLDOUT_FRACTION = 0.7
EXHAUSTIVE_LIMIT = 4096  # most tuples an exhaustive search scores; "auto" enumerates up to 256
_AUTO_LIMIT = 256
_VAR_FLOOR = 1e-24  # relative floor on residual variances (noise-free data)
SEARCHES = ("auto", "exhaustive", "greedy")


@dataclass(frozen=True, eq=False)
class IndexSelection:
    """Result of :func:`select_indices`.

    Attributes
    ----------
    best
        The index tuple with the lowest score (ties go to fewer parameters).
    scores
        Index tuple -> score (lower is better; ``inf`` where the fit failed), for every tuple
        scored.
    criterion
        ``"bic"`` or ``"holdout"``.
    rejected
        Index tuple -> why its fit failed (rank deficiency, too few samples).
    fit
        :func:`~ssme_detect.ident.fit.fit_alpha` of ``best`` on all the data.
    search
        ``"exhaustive"``, ``"greedy"`` or ``"given"`` (the candidates were given).
    """

    best: tuple[int, ...]
    scores: Mapping[tuple[int, ...], float]
    criterion: str
    rejected: Mapping[tuple[int, ...], str]
    fit: AlphaFit
    search: str = "exhaustive"


def _prediction_error(model: AlphaModel, du: np.ndarray, dy: np.ndarray, start: int) -> np.ndarray:
    """One-step prediction errors :math:`y - C x_f` from ``start`` on, rows stacked."""
    xf = model.deadbeat_states(du, dy)
    e = dy - xf @ model.c.T
    return e[:, start:].reshape(-1, model.p)


def _admissible(
    indices: tuple[int, ...], m: int, n_rec: int, n_samples: int, min_rows: int
) -> bool:
    st = AlphaStructure(indices, m)
    return n_rec * (n_samples - st.mu) >= min_rows * max(regression_widths(st))


class _Scorer:
    """The score of one tuple, memoised; failures are ``inf`` with their reason kept."""

    def __init__(
        self, du: np.ndarray, dy: np.ndarray, criterion: str, dt: float, start: int
    ) -> None:
        self.du, self.dy, self.criterion, self.dt, self.start = du, dy, criterion, dt, start
        self.scores: dict[tuple[int, ...], float] = {}
        self.rejected: dict[tuple[int, ...], str] = {}

    def __call__(self, cand: tuple[int, ...]) -> float:
        if cand not in self.scores:
            try:
                self.scores[cand] = self._score(cand)
            except DataError as exc:
                self.scores[cand] = math.inf
                self.rejected[cand] = str(exc)
        return self.scores[cand]

    def _score(self, cand: tuple[int, ...]) -> float:
        du, dy, dt, start = self.du, self.dy, self.dt, self.start
        p, m = dy.shape[2], du.shape[2]
        if self.criterion == "bic":
            model = fit_alpha(du, dy, cand, dt=dt, stability="ignore").model
            e = _prediction_error(model, du, dy, start)
            r = e @ model.h.T
            var_y = np.var(dy[:, start:].reshape(-1, p), axis=0)
            sig2 = np.maximum(np.mean(r * r, axis=0), _VAR_FLOOR * var_y)
            log_var = float(np.sum(np.log(np.maximum(sig2, np.finfo(float).tiny))))
            k = AlphaStructure(cand, m).n_params
            return float(e.shape[0] * log_var + k * math.log(e.shape[0]))
        n_fit = int(HOLDOUT_FRACTION * dy.shape[1])
        model = fit_alpha(du[:, :n_fit], dy[:, :n_fit], cand, dt=dt, stability="ignore").model
        e = _prediction_error(model, du, dy, max(n_fit, start))
        ref = dy[:, max(n_fit, start) :].reshape(-1, p)
        rms = np.sqrt(np.mean(e * e, axis=0))
        return float(np.mean(rms / np.maximum(np.std(ref, axis=0), 1e-300)))


def _greedy(score: _Scorer, p: int, max_index: int, ok: Callable[[tuple[int, ...]], bool]) -> None:
    """Forward search from all ones: raise the index that lowers the score most."""
    here = (1,) * p
    best = score(here)
    while True:
        raised = [(*here[:i], here[i] + 1, *here[i + 1 :]) for i in range(p) if here[i] < max_index]
        steps = [c for c in raised if ok(c)]
        scored = [(score(c), c) for c in steps]
        if not scored:
            return
        s, c = min(scored)
        if not s < best:
            return
        here, best = c, s


def select_indices(
    u: np.ndarray,
    y: np.ndarray,
    *,
    max_index: int = 3,
    criterion: str = "bic",
    dt: float = 1.0,
    y0: np.ndarray | None = None,
    u0: np.ndarray | None = None,
    candidates: Iterable[Sequence[int]] | None = None,
    search: str = "auto",
    min_rows: int = 10,
    stability: str = "warn",
) -> IndexSelection:
    r"""Choose observability indices by an information criterion or a hold-out test.

    ``"bic"``: fit every candidate on all the data and take its one-step prediction errors
    :math:`e(n) = y(n) - C x_f(n)` (eqs. 7-8) on the samples common to all candidates
    (:math:`n \ge` the largest index that can occur, :math:`N_c` rows in all). Their images
    :math:`r = H e` are the residuals of the per-output regressions, and the score is the
    Gaussian BIC of these equation errors taken as independent,

    .. math::

        \mathrm{BIC} = N_c \sum_{i=1}^p \log \hat\sigma_i^2 + k \log N_c,
        \qquad \hat\sigma_i^2 = \frac{1}{N_c} \sum_n r_i(n)^2,

    with :math:`k` = ``n_params``. (By Hadamard's inequality the sum is
    :math:`\ge \log\det\hat\Sigma_e`, with equality when the :math:`r_i` are
    uncorrelated; the log-determinant itself is avoided because an under-fitted structure
    can leave exactly collinear errors and :math:`\log\det = -\infty`.) Each
    :math:`\hat\sigma_i^2` is floored at :math:`10^{-24}` times the variance of
    :math:`y_i`, so that noise-free data give finite scores.

    ``"holdout"``: fit on the first 70 % of every record and score the mean over outputs of
    the one-step NRMSE (RMS error over the standard deviation of the output) on the rest.

    Parameters
    ----------
    u, y
        As :func:`~ssme_detect.ident.fit.fit_alpha`.
    max_index
        Largest index a default candidate may have.
    criterion
        ``"bic"`` or ``"holdout"``.
    dt, y0, u0
        As :func:`~ssme_detect.ident.fit.fit_alpha`.
    candidates
        Index tuples to compare instead of a search.
    search
        ``"exhaustive"``: every admissible tuple with entries ``1..max_index`` (refused above
        4096 tuples); ``"greedy"``: the forward search of the module docstring; ``"auto"``
        (default): exhaustive up to 256 tuples, greedy beyond.
    min_rows
        Rows each output's regression needs per regressor for a tuple to be admissible.
    stability
        Passed to the final fit of the best tuple (candidates are scored without the check).

    Returns
    -------
    IndexSelection
    """
    if criterion not in ("bic", "holdout"):
        raise ConfigError(f"criterion must be 'bic' or 'holdout'; got {describe(criterion)}")
    if search not in SEARCHES:
        raise ConfigError(f"search must be one of {', '.join(SEARCHES)}; got {describe(search)}")
    for name, value in (("max_index", max_index), ("min_rows", min_rows)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{name} must be an integer >= 1; got {describe(value)}")
    du, dy, _, _ = _prepare(u, y, y0, u0)
    n_rec, n_samples, p = dy.shape
    m = du.shape[2]

    def ok(c: tuple[int, ...]) -> bool:
        return _admissible(c, m, n_rec, n_samples, min_rows)

    if candidates is not None:
        cands = [_structure(c, m).indices for c in candidates]
        bad = [c for c in cands if len(c) != p]
        if bad:
            raise ConfigError(f"candidates must have {p} indices each (one per output); got {bad}")
        if not cands:
            raise ConfigError("candidates is empty; give at least one index tuple")
        kind = "given"
        scorer = _Scorer(du, dy, criterion, dt, max(max(c) for c in cands))
        for c in sorted(set(cands), key=lambda c: (AlphaStructure(c, m).n_params, c)):
            scorer(c)
    else:
        if not ok((1,) * p):
            need = (
                math.ceil(min_rows * max(regression_widths(AlphaStructure((1,) * p, m))) / n_rec)
                + 1
            )
            raise DataError(
                f"u and y have {n_samples} samples per record ({n_rec} record(s)); even indices "
                f"all 1 need {need} for {min_rows} rows per regressor (min_rows); give more data "
                "or a smaller min_rows"
            )
        total = max_index**p
        kind = (
            "exhaustive"
            if (search == "exhaustive" or (search == "auto" and total <= _AUTO_LIMIT))
            else "greedy"
        )
        if kind == "exhaustive" and total > EXHAUSTIVE_LIMIT:
            raise ConfigError(
                f"search='exhaustive' would score {max_index}**{p} = {total} index tuples (at most "
                f"{EXHAUSTIVE_LIMIT}); use search='greedy' or 'auto', a smaller max_index, or "
                "candidates"
            )
        scorer = _Scorer(du, dy, criterion, dt, max_index)
        if kind == "exhaustive":
            admissible = [c for c in itertools.product(range(1, max_index + 1), repeat=p) if ok(c)]
            for c in sorted(admissible, key=lambda c: (AlphaStructure(c, m).n_params, c)):
                scorer(c)
        else:
            _greedy(scorer, p, max_index, ok)
    scores = scorer.scores
    best = min(scores, key=lambda c: (scores[c], AlphaStructure(c, m).n_params, c))
    if math.isinf(scores[best]):
        raise DataError(
            f"no candidate index tuple could be fitted to u and y; first failure: "
            f"{next(iter(scorer.rejected.values()))}"
        )
    return IndexSelection(
        best=best,
        scores=MappingProxyType(dict(scores)),
        criterion=criterion,
        rejected=MappingProxyType(dict(scorer.rejected)),
        fit=fit_alpha(u, y, best, dt=dt, y0=y0, u0=u0, stability=stability),
        search=kind,
    )
