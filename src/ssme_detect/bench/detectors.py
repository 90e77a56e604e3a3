r"""The benchmarked detectors: every test on every residual source, and two baselines.

Each is a :class:`DetectorDesign`: everything but the threshold, which
:mod:`~ssme_detect.bench.thresholds` sets for the campaign's false-alarm rate. The
designs use only fault-free data and the linked model:

``np/<src>``
    The paper's Neyman-Pearson test on each channel, :math:`\max_i |r_i|/\sigma_i > c`.
``chi2/<src>``
    :math:`r^\top S^{-1} r > c` on the whitened residual.
``cusum/<src>``, ``sprt/<src>``
    A bank (:class:`~ssme_detect.detect.bank.DetectorBank`) of two-sided CUSUMs
    (repeated SPRTs, :math:`\beta = 0.01`) for the residual shift of each valve falling
    ``design_deficit_deg`` short of its command: :math:`\nu_v = \delta_d\,\bar G_v`, with
    :math:`\bar G_v` the mean over the GLR window of the valve's signature at 100 % / MR
    6.0 (:func:`~ssme_detect.detect.signature.fault_signature`; for ``kalman`` the
    filter's innovations of the model's own response).
``glr/<src>``
    The GLR for a step of unknown size on the two valves (:math:`q = 2`), with the
    dynamic signature :math:`G(i)` over ``glr_window`` candidate onsets.
``bind/dy2c``
    The binding test (:class:`~ssme_detect.bench.binding.BindingCUSUM`) on ``dy2c``: a
    member per valve and ``design_deficit_deg`` whose expected trace follows the
    command, as a valve that may not open above where it bound would leave it, through
    the model's dynamic signature :math:`G(i)` at the grid point nearest the request
    (:data:`~ssme_detect.bench.sources.BINDING_GRID_STEPS`), whitened per sample.
``redline``
    Limits on each output about its trim value at the request (the ``static`` source),
    :math:`\max_i |y_i - y_{0,i}(r)|/\sigma_i > c`.
``cmd-vs-pos``
    :math:`\max_v |u_v - \theta_v|/\sigma_v > c`: command against measured position.
``np/oracle``, ``chi2/oracle``, ``cusum/oracle``, ``glr/oracle``
    *References, not contenders*: the same tests on the oracle's residual
    :math:`y - y^{nom}` (the exact fault-free trajectory; no model error), the CUSUM
    bank and the GLR with the ``dy2`` designs (on that residual a valve's trace is the
    model's own response to it, the state-space model's input signature). Beside the
    model-based tests and the oracle they split the distance to the bound into the
    model's error (``<test>/dy2`` against ``<test>/oracle``) and the test's design
    (``<test>/oracle`` against the oracle, which also knows the fault's signature along
    the run and when it starts). :data:`REFERENCES` names them; they are never "the
    best detector".

:math:`S` and :math:`\sigma_i` are the sample covariance and standard deviations of the
source on the fault-free design runs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ssme_detect.bench.binding import BindingCUSUM, schedule_grid
from ssme_detect.bench.sources import BINDING_GRID_STEPS, MODEL_SOURCES, SourceModels
from ssme_detect.core.errors import ConfigError
from ssme_detect.detect.bank import DetectorBank
from ssme_detect.detect.base import SequentialDetector
from ssme_detect.detect.cusum import CUSUM
from ssme_detect.detect.gaussian import GaussianShift
from ssme_detect.detect.glr import GLR
from ssme_detect.detect.signature import fault_signature
from ssme_detect.detect.sprt import SPRT
from ssme_detect.detect.threshold import NPThreshold
from ssme_detect.residuals.generators import StateSpaceModel

__all__ = [
    "DESIGN_POINT",
    "REFERENCES",
    "SPRT_BETA",
    "TESTS",
    "DetectorDesign",
    "design_detectors",
    "signatures",
]

#: Designs that read what no detector may (the exact fault-free trajectory).
REFERENCES: tuple[str, ...] = ("np/oracle", "chi2/oracle", "cusum/oracle", "glr/oracle")
#: The tests run on every model-based source.
TESTS: tuple[str, ...] = ("np", "chi2", "cusum", "sprt", "glr")
#: Schedule point (power % RPL, MR) of the design signatures.
DESIGN_POINT: tuple[float, float] = (100.0, 6.0)
#: Missed-detection probability of one SPRT (sets its lower boundary).
SPRT_BETA = 0.01
_VALVES = ("opov", "fpov")


@dataclass(frozen=True, eq=False)
class DetectorDesign:
    """A detector without its threshold.

    Attributes
    ----------
    name
        ``"<test>/<source>"`` or a baseline's name.
    test
        ``np``, ``chi2``, ``cusum``, ``sprt`` or ``glr``.
    source
        The residual source it reads.
    cov
        Fault-free covariance of the source.
    shifts
        Design shifts of the CUSUM and SPRT banks (one per valve and design deficit).
    signature
        GLR signature ``(window, p, 2)``.
    members
        A name per shift (``"opov"``, or ``"opov@0.1deg"`` with several deficits); the
        valves' names by default.
    deficits
        The binding test's deficits [deg] (its step signature is ``signature``).
    """

    name: str
    test: str
    source: str
    cov: np.ndarray
    shifts: tuple[np.ndarray, ...] = ()
    signature: np.ndarray | None = None
    members: tuple[str, ...] = ()
    deficits: tuple[float, ...] = ()

    def build(self, threshold: float, *, restart: bool = True) -> SequentialDetector:
        """The detector with ``threshold`` (its statistic's units)."""
        h = float(threshold)
        if self.test in ("np", "chi2"):
            mode = "channel" if self.test == "np" else "chi2"
            return NPThreshold(self.cov, 0.01, mode=mode, threshold=h)
        if self.test == "cusum":
            members: list[SequentialDetector] = [
                CUSUM(GaussianShift(nu, self.cov), h, two_sided=True) for nu in self.shifts
            ]
            return DetectorBank(members, names=self.members or _VALVES, restart=restart)
        if self.test == "sprt":
            members = [
                SPRT(GaussianShift(nu, self.cov), 1e-3, SPRT_BETA, two_sided=True, upper=h)
                for nu in self.shifts
            ]
            return DetectorBank(members, names=self.members or _VALVES, restart=restart)
        if self.test == "bind":
            if self.signature is None:
                raise ConfigError(f"{self.name}: a binding design needs a signature; got None")
            return BindingCUSUM(self.signature, self.deficits, h, restart=restart)
        if self.test == "glr":
            if self.signature is None:
                raise ConfigError(f"{self.name}: a GLR design needs a signature; got None")
            w = int(self.signature.shape[0])
            return GLR(self.cov, h, window=w, signature=self.signature, restart=restart)
        raise ConfigError(f"unknown test {self.test!r}")


def signatures(models: SourceModels, window: int) -> dict[str, np.ndarray]:
    """Valve signatures ``(window, p, 2)`` of each model-based source at the design point."""
    lm = models.linked
    r = np.asarray(DESIGN_POINT)
    out = {
        "dy2": fault_signature(lm, window=window, kind="input", residual="model", r=r),
        "dy1": fault_signature(lm, window=window, kind="input", residual="filter", r=r),
    }
    # the Kalman filter's innovations of the model's own response to a unit valve step,
    # after a run-in that brings its gains to their steady state
    run_in = 100
    n = run_in + window
    sched = np.broadcast_to(r, (1, n, 2)).copy()
    u0 = lm.scheduled(r).u0
    y0 = lm.scheduled(r).y0
    g = np.empty((window, lm.n_outputs, lm.n_inputs))
    for j in range(lm.n_inputs):
        cmd = np.broadcast_to(u0, (1, n, lm.n_inputs)).copy()
        actual = cmd.copy()
        actual[0, run_in:, j] += 1.0
        zeros = np.zeros((1, n, lm.n_outputs))
        y = StateSpaceModel(lm).run(actual, zeros, sched).prediction
        y[0, :run_in] = y0
        g[:, :, j] = models.kalman.run(cmd, y, sched).innovations[0, run_in:]
    out["kalman"] = g
    # dy2's signature at every point of the binding test's grid
    grid = schedule_grid(lm.hull_lo, lm.hull_hi, np.asarray(BINDING_GRID_STEPS))
    out["bind"] = np.stack(
        [
            fault_signature(lm, window=window, kind="input", residual="model", r=point)
            for point in grid
        ]
    )
    if models.conditional is not None:
        # dy2's signature whitened in the design point's steady cell
        at = np.concatenate([r, np.zeros_like(r)])
        white = models.conditional.whitened(np.swapaxes(out["dy2"], 1, 2), at)
        out["dy2c"] = np.swapaxes(white, 1, 2)
    return out


def design_detectors(
    fault_free: Mapping[str, np.ndarray],
    models: SourceModels,
    *,
    window: int,
    design_deficit_deg: float | tuple[float, ...],
) -> list[DetectorDesign]:
    r"""Every benchmarked design from fault-free sources ``{source: (R, N, p)}``.

    With several ``design_deficit_deg`` the CUSUM and SPRT banks hold a member per valve
    and deficit :math:`\delta_d`, shift :math:`\nu_{v,d} = \delta_d \bar G_v`.
    """
    deficits = (
        tuple(design_deficit_deg)
        if isinstance(design_deficit_deg, tuple | list)
        else (design_deficit_deg,)
    )
    covs = {name: _cov(arr) for name, arr in fault_free.items() if name != "dy2b"}
    sigs = signatures(models, window)
    designs: list[DetectorDesign] = []
    for src in MODEL_SOURCES:
        if src in covs:
            designs += _tests_on(src, TESTS, covs[src], sigs[src], deficits)
    if "dy2b" in fault_free and "dy2c" in covs:
        designs.append(
            DetectorDesign(
                "bind/dy2c", "bind", "dy2b", covs["dy2c"], signature=sigs["bind"], deficits=deficits
            )
        )
    designs.append(DetectorDesign("redline", "np", "static", covs["static"]))
    designs.append(DetectorDesign("cmd-vs-pos", "np", "cmdpos", covs["cmdpos"]))
    tests = tuple(name.split("/")[0] for name in REFERENCES)
    designs += _tests_on("oracle", tests, covs["oracle"], sigs["dy2"], deficits)
    return designs


def _tests_on(
    src: str, tests: tuple[str, ...], cov: np.ndarray, g: np.ndarray, deficits: tuple[float, ...]
) -> list[DetectorDesign]:
    mean = [g[:, :, j].mean(axis=0) for j in range(g.shape[2])]
    shifts = tuple(d * m for d in deficits for m in mean)
    names = tuple(v if len(deficits) == 1 else f"{v}@{d:g}deg" for d in deficits for v in _VALVES)
    bank = ("cusum", "sprt")
    return [
        DetectorDesign(
            f"{test}/{src}",
            test,
            src,
            cov,
            shifts if test in bank else (),
            g if test == "glr" else None,
            names if test in bank else (),
        )
        for test in tests
    ]


def _cov(arr: np.ndarray) -> np.ndarray:
    flat = arr.reshape(-1, arr.shape[-1])
    flat = flat[np.all(np.isfinite(flat), axis=1)]
    c = np.atleast_2d(np.cov(flat.T))
    # a channel without variance (a noise-free, exactly tracked one) gets a tiny floor so
    # that the covariance stays positive definite
    floor = 1e-12 * max(float(np.trace(c)), 1e-300)
    return c + floor * np.eye(c.shape[0])
