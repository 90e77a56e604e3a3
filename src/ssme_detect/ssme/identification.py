"""Identification of the SSME: 25 point models, the linked model, and their validation.

A composition layer above :mod:`ssme_detect.engine`, :mod:`ssme_detect.ident` and
:mod:`ssme_detect.residuals.generators` (the generic identification code knows nothing of the
engine; this module puts the three together for the SSME).

The pipeline of the paper's "Process Modeling" section, on this project's engine model:

1. trim the engine on a grid of operating points (requested power x MR);
2. excite both valve commands with independent random-hold PRBS around each trim and
   record the four outputs (noise-free, as the paper assumes), sampled at 0.04 s;
3. identify an alpha-canonical point model at each point (one structure for all,
   given or selected from the data by BIC summed over the points);
4. link them: regress parameters and trims on (power, MR);
5. validate on a request profile not used in fitting, against the nonlinear engine:
   the linked state-space model (free run, eqs. 9-10), the linked filter (eqs. 7-8),
   the persistence predictor y(n-1), and one global linear N4SID model fitted to the
   same records with its order chosen by cross-validation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from ssme_detect.core.data import Run
from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.engine import EngineModel, RequestProfile, SSMEPlant, paper_profile, simulate, trim
from ssme_detect.engine.channels import (
    COMMAND_INPUTS,
    PAPER_OUTPUTS,
    SAMPLE_INTERVAL_S,
    SCHEDULE_NAMES,
)
from ssme_detect.ident.excitation import prbs
from ssme_detect.ident.fit import AlphaFit, fit_alpha
from ssme_detect.ident.global_linear import GlobalLinearModel, fit_n4sid, nrmse, select_order_cv
from ssme_detect.ident.linked import LinkedModel, OperatingPoint, link_point_models
from ssme_detect.ident.selection import IndexSelection, select_indices
from ssme_detect.residuals.generators import StateSpaceModel, StateVariableFilter

__all__ = [
    "IdentificationResult",
    "IdentificationSettings",
    "ProfileEvaluation",
    "command_deviation_from_trim",
    "evaluate_on_profile",
    "identify_linked",
    "identify_ssme",
    "validation_profile",
]

INPUTS = COMMAND_INPUTS
SCHEDULE = SCHEDULE_NAMES


def validation_profile() -> RequestProfile:
    """A 24 s request history that sweeps the envelope, not used in fitting.

    Power 75, 75, 105, 105, 85, 85, 100, 100, 70, 70, 90% and MR 6.2, 6.2, 5.7, 5.7, 6.4,
    6.4, 5.9, 5.6, 6.1, 6.3, 6.0 at t = 0, 2, 5, 7, 9, 12, 14, 17, 19, 22, 24 s.
    """
    return RequestProfile(
        t_s=np.array([0.0, 2.0, 5.0, 7.0, 9.0, 12.0, 14.0, 17.0, 19.0, 22.0, 24.0]),
        power_pct=np.array([75.0, 75.0, 105.0, 105.0, 85.0, 85.0, 100.0, 100.0, 70.0, 70.0, 90.0]),
        mr=np.array([6.2, 6.2, 5.7, 5.7, 6.4, 6.4, 5.9, 5.6, 6.1, 6.3, 6.0]),
        name="validation",
    )


@dataclass(frozen=True)
class IdentificationSettings:
    """Settings of :func:`identify_ssme`.

    Defaults: the paper's 25 operating points; observability indices selected from the
    data by BIC (``indices=None``; give ``(1, 1, 1, 1)`` for the paper's structure);
    Tikhonov level of the point-model least squares chosen on the tuning run
    (``ridge=None``); polynomial terms up to total degree 4, chosen by PRESS.

    The PRBS amplitude (2 deg on each valve) is about twice the largest deviation of the
    controller's commands from the trim of the request on the ``paper`` profile
    (``IdentificationResult.extra["tuning_command_deviation_deg"]``, about 1.0 and 1.3
    deg), so that each point model is a linearisation over the range of deviations the
    residual generators meet in operation rather than a small-signal one.
    """

    indices: tuple[int, ...] | None = None
    n_power: int = 5
    n_mr: int = 5
    power_range: tuple[float, float] = (67.0, 109.0)
    mr_range: tuple[float, float] = (5.5, 6.5)
    n_samples: int = 1500
    amplitude_deg: float = 2.0
    min_hold: int = 1
    max_hold: int = 4
    dt: float = SAMPLE_INTERVAL_S
    seed: int = 0
    max_degree: int = 4
    basis: str = "total"
    ridge: float | None = None
    ridge_candidates: tuple[float, ...] = (0.0, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3)
    max_index: int = 2
    compare_indices: tuple[int, ...] | None = (1, 1, 1, 1)
    n4sid_orders: tuple[int, ...] = (2, 3, 4, 6, 8)
    n4sid_block_rows: int = 10

    def __post_init__(self) -> None:
        if self.n_power < 2 or self.n_mr < 2:
            raise ConfigError(
                f"the grid needs at least 2 x 2 points; got {self.n_power} x {self.n_mr}"
            )
        if self.indices is not None and len(self.indices) != len(PAPER_OUTPUTS):
            raise ConfigError(
                f"indices must give one observability index per output ({len(PAPER_OUTPUTS)});"
                f" got {describe(self.indices)}"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain-dictionary form (for provenance and cache keys)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True, eq=False)
class ProfileEvaluation:
    """The linked model, the filter, persistence and the global model on one profile."""

    t_s: np.ndarray
    y: np.ndarray
    u: np.ndarray
    r: np.ndarray
    y_model: np.ndarray
    y_filter: np.ndarray
    y_global: np.ndarray | None
    nrmse: dict[str, dict[str, float]]


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """Everything :func:`identify_ssme` produced."""

    settings: IdentificationSettings
    points: tuple[OperatingPoint, ...]
    fits: tuple[AlphaFit, ...]
    linked: LinkedModel
    selection: IndexSelection | None
    global_model: GlobalLinearModel
    global_order_scores: dict[int, float]
    validation: ProfileEvaluation
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def indices(self) -> tuple[int, ...]:
        """Observability indices of the point models."""
        return self.linked.structure.indices


def _grid(s: IdentificationSettings) -> list[tuple[float, float]]:
    powers = np.linspace(*s.power_range, s.n_power)
    mrs = np.linspace(*s.mr_range, s.n_mr)
    return [(float(p), float(m)) for p in powers for m in mrs]


@lru_cache(maxsize=8)
def _profile_run(model: EngineModel, profile: RequestProfile, dt: float) -> Run:
    """The nominal engine flying ``profile`` (replay, noise-free), simulated once.

    The ridge candidates, the comparison structure, the command deviations and the
    figures all score models on the same runs of the paper and validation profiles.
    """
    return simulate(profile, noise="none", model=model, dt=dt)


def command_deviation_from_trim(
    model: EngineModel, profile: RequestProfile, dt: float = SAMPLE_INTERVAL_S, n_points: int = 41
) -> list[float]:
    """Largest |command - trim(request)| of each valve over ``profile`` (replay run) [deg]."""
    run = _profile_run(model, profile, dt)
    idx = np.unique(np.linspace(0, run.n_samples - 1, n_points).astype(int))
    power, mr = profile.at(run.t_s[idx])
    u0 = np.array(
        [
            [tp.opov_deg, tp.fpov_deg]
            for tp in (trim(model, float(p), float(m)) for p, m in zip(power, mr, strict=True))
        ]
    )
    du = run.select(list(INPUTS), truth=True)[idx] - u0
    return [float(v) for v in np.max(np.abs(du), axis=0)]


def evaluate_on_profile(
    linked: LinkedModel,
    profile: RequestProfile,
    model: EngineModel,
    global_model: GlobalLinearModel | None = None,
    dt: float = SAMPLE_INTERVAL_S,
) -> ProfileEvaluation:
    """Run the engine on ``profile`` (replay, noise-free) and score the models on it."""
    run = _profile_run(model, profile, dt)
    y = run.select(list(PAPER_OUTPUTS), truth=True)
    u = run.select(list(INPUTS), truth=True)
    power, mr = profile.at(run.t_s)
    r = np.stack([power, mr], axis=1)
    y_model = StateSpaceModel(linked).run(u, y, r).prediction
    y_filter = StateVariableFilter(linked).run(u, y, r).prediction
    persistence = np.vstack([y[:1], y[:-1]])
    scores = {
        "model": nrmse(y, y_model),
        "filter": nrmse(y, y_filter),
        "persistence": nrmse(y, persistence),
    }
    y_global = None
    if global_model is not None:
        y_global = global_model.simulate(u)
        scores["global_linear"] = nrmse(y, y_global)
    named = {k: {o: float(v[i]) for i, o in enumerate(PAPER_OUTPUTS)} for k, v in scores.items()}
    return ProfileEvaluation(run.t_s, y, u, r, y_model, y_filter, y_global, named)


@dataclass(frozen=True, eq=False)
class _Stage:
    points: tuple[OperatingPoint, ...]
    u: np.ndarray
    y: np.ndarray
    selection: Any
    indices: tuple[int, ...]
    ridge: float
    ridge_scores: Any
    fits: tuple[AlphaFit, ...]
    linked: LinkedModel


def _experiments_and_link(
    s: IdentificationSettings, eng: EngineModel, say: Callable[[str], None]
) -> _Stage:
    say("trimming the operating points")
    grid = _grid(s)
    trims = [trim(eng, p, m) for p, m in grid]
    plant = SSMEPlant(model=eng, dt=s.dt)
    # one excitation for every point (common random numbers): the point models' errors
    # of structure then vary smoothly over the grid, and so do their parameters
    excitation = prbs(
        s.n_samples, 2, s.amplitude_deg, min_hold=s.min_hold, max_hold=s.max_hold, rng=s.seed
    )
    u = np.stack([np.array([t.opov_deg, t.fpov_deg]) + excitation for t in trims])
    say(f"simulating {len(grid)} identification experiments")
    y = plant.simulate(u)
    points = tuple(
        OperatingPoint(
            (p, m),
            np.array([t.opov_deg, t.fpov_deg]),
            np.array([t.outputs[o] for o in PAPER_OUTPUTS]),
        )
        for (p, m), t in zip(grid, trims, strict=True)
    )

    say("selecting observability indices")
    du = u - np.stack([pt.u0 for pt in points])[:, None, :]
    dy = y - np.stack([pt.y0 for pt in points])[:, None, :]
    selection = select_indices(du, dy, max_index=s.max_index, dt=s.dt)
    indices = tuple(s.indices if s.indices is not None else selection.best)

    say(f"identifying and linking {len(points)} point models with indices {indices}")
    ridge, ridge_scores, fits, linked = _identify_and_link(u, y, points, indices, s, eng)
    return _Stage(points, u, y, selection, indices, ridge, ridge_scores, tuple(fits), linked)


def identify_linked(
    settings: IdentificationSettings | None = None,
    model: EngineModel | None = None,
    progress: Callable[[str], None] | None = None,
) -> LinkedModel:
    """The linked model of :func:`identify_ssme`, without its baseline and validation.

    The same experiments, indices, point models and link (the model is identical), less
    the N4SID baseline, the validation profile and the comparison of indices, which take
    more than half of :func:`identify_ssme`'s time and which the model does not use.
    """
    s = settings or IdentificationSettings()
    return _experiments_and_link(s, model or EngineModel(), progress or (lambda _m: None)).linked


def identify_ssme(
    settings: IdentificationSettings | None = None,
    model: EngineModel | None = None,
    progress: Callable[[str], None] | None = None,
) -> IdentificationResult:
    """Identify the point models and the linked model of the SSME and validate them."""
    s = settings or IdentificationSettings()
    eng = model or EngineModel()
    say = progress or (lambda _msg: None)
    st = _experiments_and_link(s, eng, say)
    u, y, points, indices = st.u, st.y, st.points, st.indices
    selection, ridge, ridge_scores, fits, linked = (
        st.selection, st.ridge, st.ridge_scores, st.fits, st.linked
    )  # fmt: skip

    say("fitting the global linear (N4SID) baseline")
    rec_u = list(u)
    rec_y = list(y)
    order, order_scores = select_order_cv(
        rec_u, rec_y, s.n4sid_orders, block_rows=s.n4sid_block_rows
    )
    global_model = fit_n4sid(rec_u, rec_y, order, block_rows=s.n4sid_block_rows)

    say("validating on the validation profile")
    validation = evaluate_on_profile(linked, validation_profile(), eng, global_model, s.dt)
    comparison: dict[str, Any] = {}
    if s.compare_indices is not None and tuple(s.compare_indices) != tuple(indices):
        alt = tuple(s.compare_indices)
        say(f"comparing with indices {alt}")
        alt_ridge, _, alt_fits, alt_linked = _identify_and_link(u, y, points, alt, s, eng)
        with np.errstate(all="ignore"):
            alt_eval = evaluate_on_profile(alt_linked, validation_profile(), eng, None, s.dt)
        comparison = {
            "indices": list(alt),
            "ridge": alt_ridge,
            "nrmse": alt_eval.nrmse,
            "one_step_residual_std": np.median([f.residual_std for f in alt_fits], axis=0),
            "selected_one_step_residual_std": np.median([f.residual_std for f in fits], axis=0),
        }
    return IdentificationResult(
        s,
        points,
        fits,
        linked,
        selection,
        global_model,
        order_scores,
        validation,
        {
            "ridge": ridge,
            "ridge_scores": ridge_scores,
            "comparison": comparison,
            "tuning_command_deviation_deg": command_deviation_from_trim(eng, paper_profile(), s.dt),
        },
    )


def _link(
    points: tuple[OperatingPoint, ...], fits: tuple[AlphaFit, ...], s: IdentificationSettings
) -> LinkedModel:
    return link_point_models(
        points,
        fits,
        max_degree=s.max_degree,
        basis=s.basis,
        schedule_names=SCHEDULE,
        input_names=INPUTS,
        output_names=PAPER_OUTPUTS,
    )


def _identify_and_link(
    u: np.ndarray,
    y: np.ndarray,
    points: tuple[OperatingPoint, ...],
    indices: tuple[int, ...],
    s: IdentificationSettings,
    eng: EngineModel,
) -> tuple[float, dict[float, float], tuple[AlphaFit, ...], LinkedModel]:
    """Ridge level (given or chosen on the tuning run), point models and linked model."""
    ridge, scores = (
        (s.ridge, {}) if s.ridge is not None else _select_ridge(u, y, points, indices, s, eng)
    )
    fits = _fit_points(u, y, points, indices, s, ridge)
    return ridge, scores, fits, _link(points, fits, s)


def _fit_points(
    u: np.ndarray,
    y: np.ndarray,
    points: tuple[OperatingPoint, ...],
    indices: tuple[int, ...],
    s: IdentificationSettings,
    ridge: float,
) -> tuple[AlphaFit, ...]:
    return tuple(
        fit_alpha(u[i], y[i], indices, dt=s.dt, y0=pt.y0, u0=pt.u0, ridge=ridge)
        for i, pt in enumerate(points)
    )


def _select_ridge(
    u: np.ndarray,
    y: np.ndarray,
    points: tuple[OperatingPoint, ...],
    indices: tuple[int, ...],
    s: IdentificationSettings,
    eng: EngineModel,
) -> tuple[float, dict[float, float]]:
    """Ridge level chosen on a tuning run that is neither fitting nor validation data.

    For each candidate the point models are fitted and linked; on the ``paper`` profile
    (flown by the controller on the nominal engine, noise-free) the linked model runs
    free (eqs. 9-10) and the linked filter predicts one step ahead (eqs. 7-8). The score
    is the sum of their mean NRMSEs, each divided by its best value over the candidates,
    so that neither residual generator is sacrificed to the other. The small-signal
    identification records cannot make this choice: shrinkage that suits them costs
    accuracy along large transients. Unstable linked models score infinity.
    """
    tuning = paper_profile()
    free: dict[float, float] = {}
    one_step: dict[float, float] = {}
    for ridge in s.ridge_candidates:
        fits = _fit_points(u, y, points, indices, s, ridge)
        try:
            linked = _link(points, fits, s)
        except Exception:  # a regression that cannot be fitted disqualifies the level
            free[ridge] = one_step[ridge] = float("inf")
            continue
        with np.errstate(all="ignore"):
            ev = evaluate_on_profile(linked, tuning, eng, None, s.dt)
        e_free = np.mean(list(ev.nrmse["model"].values()))
        e_step = np.mean(list(ev.nrmse["filter"].values()))
        free[ridge] = float(e_free) if np.isfinite(e_free) else float("inf")
        one_step[ridge] = float(e_step) if np.isfinite(e_step) else float("inf")
    best_free = min(free.values())
    best_step = min(one_step.values())
    scores = {k: free[k] / best_free + one_step[k] / best_step for k in free}
    best = min(scores, key=scores.__getitem__)
    return best, scores
