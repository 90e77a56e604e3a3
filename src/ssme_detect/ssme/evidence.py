r"""From residual records to the diagnosis level's evidence: windows, deficits, features.

:func:`gather_evidence` runs the front end on residual records of eq. (12): the alarm
window (:class:`~ssme_detect.classify.windows.AlarmWindows`), the valve deficits in it
(:func:`~ssme_detect.ssme.deficits.estimate_deficits`, scheduled at the midpoint operating
point) and the hypothesis-fit features (:func:`~ssme_detect.ssme.features.
window_features`). :func:`base_estimate` is the model's own reading of a fault's
magnitude from that evidence, which the severity ensembles correct:

==========================  ========================================================
``<valve>-stuck``           stuck angle: median valve position where bound [deg]
``<valve>-frozen``          held position: median valve position where it does not
                            follow its command (:math:`|\hat d| \ge 0.3` deg) [deg]
``<valve>-drift``           slope of the deficit [deg/s]
``sensor-bias:<channel>``   mean unexplained residual of the channel [its unit]
``sensor-drift:<channel>``  its slope [unit/s]
anything else               0 (the ensemble learns the magnitude outright)
==========================  ========================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ssme_detect.classify.windows import AlarmWindows, WindowSelection
from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.engine.plant import PAPER_OUTPUTS
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.ssme.deficits import DeficitEstimate, estimate_deficits, stuck_severity
from ssme_detect.ssme.engine_residuals import EngineResiduals
from ssme_detect.ssme.features import BOUND_DEG, FEATURE_NAMES, window_features

__all__ = [
    "CHANNELS",
    "Evidence",
    "base_estimate",
    "component_of",
    "gather_evidence",
    "stuck_or_frozen",
    "window_evidence",
]

#: Residual channels as named in sensor-fault labels, in the order of the residual.
CHANNELS = PAPER_OUTPUTS
_VALVES = ("opov", "fpov")


@dataclass(frozen=True, eq=False)
class Evidence:
    """The evidence of the complete windows among ``n`` records.

    Attributes
    ----------
    selection
        Alarm, onset and window of every record.
    records
        Indices of the records whose window is complete (the rows below).
    features
        ``(n_complete, len(FEATURE_NAMES))``.
    deficits
        The deficit estimate of those windows.
    noise_sd
        Noise sd of the residual channels.
    """

    selection: WindowSelection
    records: np.ndarray
    features: np.ndarray
    deficits: DeficitEstimate
    noise_sd: np.ndarray

    def __len__(self) -> int:
        return int(self.records.size)

    def take(self, rows: np.ndarray) -> Evidence:
        """The evidence of the complete windows ``rows`` alone (records renumbered)."""
        rows = np.asarray(rows, dtype=np.int64)
        rec = self.records[rows]
        s = self.selection
        sel = WindowSelection(s.alarm[rec], s.onset[rec], s.start[rec], s.complete[rec])
        d = self.deficits
        est = DeficitEstimate(d.deficit[rows], d.position[rows], d.unexplained[rows])
        return Evidence(sel, np.arange(rows.size), self.features[rows], est, self.noise_sd)


def gather_evidence(res: EngineResiduals, front_end: AlarmWindows, linked: LinkedModel) -> Evidence:
    """Windows, deficits and features of the records in ``res`` (module docstring)."""
    sel = front_end.select(res.dy2)
    dy, u, r = (front_end.extract(a, sel) for a in (res.dy2, res.u, res.r))
    dt = float(res.t_s[1] - res.t_s[0]) if res.t_s.size > 1 else linked.dt
    return window_evidence(sel, dy, u, r, front_end, linked, dt)


def window_evidence(
    sel: WindowSelection,
    dy: np.ndarray,
    u: np.ndarray,
    r: np.ndarray,
    front_end: AlarmWindows,
    linked: LinkedModel,
    dt: float,
) -> Evidence:
    """The evidence of windows already placed: ``sel`` and its complete windows ``dy``,
    ``u``, ``r`` ``(n_complete, length, .)`` of the residual (12), the commands and the
    schedule, sampled every ``dt`` s (what a monitor has gathered sample by sample)."""
    idx = np.flatnonzero(sel.complete)
    sd = np.sqrt(np.diag(front_end.cov))
    if idx.size == 0:
        empty = np.zeros((0, front_end.length, 2))
        est = DeficitEstimate(empty, empty, np.zeros((0, front_end.length, sd.size)))
        return Evidence(sel, idx, np.zeros((0, len(FEATURE_NAMES))), est, sd)
    est = estimate_deficits(linked, dy, u, r, sd**2)
    feats = window_features(est, u, sd, lead=front_end.lead, dt=dt)
    return Evidence(sel, idx, feats, est, sd)


def component_of(label: str) -> str:
    """The part a label names: ``opov``, ``fpov``, ``hpft``, ``pc_psia``, ``fuel-leak``..."""
    if label.startswith(("sensor-bias:", "sensor-drift:")):
        return label.split(":", 1)[1]
    head = label.split("-", 1)[0]
    return head if head in (*_VALVES, "hpft", "hpot") else label


def base_estimate(label: str, ev: Evidence) -> np.ndarray:
    """The model's reading of ``label``'s magnitude in each window (module docstring)."""
    n = len(ev)
    if n == 0:
        return np.zeros(0)
    names = list(FEATURE_NAMES)
    if label.endswith(("-stuck", "-frozen", "-drift")) and label.split("-")[0] in _VALVES:
        v = _VALVES.index(label.split("-")[0])
        if label.endswith("-drift"):
            return ev.features[:, names.index(f"{_VALVES[v]}.drift_rate")].copy()
        if label.endswith("-frozen"):
            return _held_position(ev.deficits, v)
        s = stuck_severity(ev.deficits, v)
        fallback = ev.deficits.position[:, :, v].max(axis=1)
        return np.where(np.isfinite(s), s, fallback)
    if label.startswith(("sensor-bias:", "sensor-drift:")):
        ch = label.split(":", 1)[1]
        if ch not in CHANNELS:
            raise ConfigError(f"sensor channel must be one of {list(CHANNELS)}; got {describe(ch)}")
        short = ("pc", "mr", "hpftp", "hpotp")[CHANNELS.index(ch)]
        what = "mean" if label.startswith("sensor-bias:") else "slope"
        sd = float(ev.noise_sd[CHANNELS.index(ch)])
        return ev.features[:, names.index(f"{short}.{what}")] * sd
    return np.zeros(n)


def _held_position(est: DeficitEstimate, v: int) -> np.ndarray:
    """Median position where the valve is off its command (all samples if it never is)."""
    pos = est.position[:, :, v]
    off = np.abs(est.deficit[:, :, v]) >= BOUND_DEG
    out: np.ndarray = np.median(pos, axis=1)
    ok = off.sum(axis=1) >= 5
    if ok.any():
        out[ok] = np.nanmedian(np.where(off[ok], pos[ok], np.nan), axis=1)
    return out


def stuck_or_frozen(ev: Evidence, valve: int, *, tail: int = 10) -> np.ndarray:
    r"""Windows where "stuck at :math:`s`" and "frozen at :math:`s`" explain alike.

    A stuck valve follows its command below :math:`s`; a frozen one does not. Before
    the valve is first bound (:math:`\hat d \le -0.3` deg) the two agree anyway (a
    valve frozen at the moment it reached :math:`s`), so they are told apart only if,
    after that, the command goes below the held position :math:`s` (:func:`base_estimate`
    of ``"<valve>-frozen"``). Where it never does (by more than the bound tolerance; the
    last ``tail`` samples, which barely reach the residual, left out), they predict the
    same positions and no classifier can choose between them. A valve never bound is
    no stuck valve: False.
    """
    d = ev.deficits
    n_s = d.deficit.shape[1] - tail
    bound = d.deficit[:, :n_s, valve] <= -BOUND_DEG
    first = np.where(bound.any(axis=1), bound.argmax(axis=1), n_s)
    cmd = d.position[:, :n_s, valve] - d.deficit[:, :n_s, valve]
    held = _held_position(d, valve)
    after = np.arange(n_s)[None, :] >= first[:, None]
    gap = np.where(after, cmd - held[:, None], np.inf)
    out: np.ndarray = bound.any(axis=1) & (gap.min(axis=1) > -BOUND_DEG)
    return out
