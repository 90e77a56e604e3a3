r"""Detectors calibrated on a plant's normal records, and run on its test records.

:func:`calibrate_records` takes the residuals of a :class:`~ssme_detect.workflow.model.PlantModel`
on records of normal operation, estimates their covariance :math:`S` on the scored samples,
builds the chosen detector on it and calibrates its threshold to a false-alarm rate per
sample or per hour (:func:`~ssme_detect.detect.calibrate.calibrate_rate`):

- ``chi2``: :math:`r^\top S^{-1} r` of each sample (:class:`~ssme_detect.detect.NPThreshold`);
- ``mewma``: the multivariate EWMA, for a shift of unknown direction
  (:class:`~ssme_detect.detect.MEWMA`, :math:`\lambda` = ``lam``);
- ``cusum``: a bank of two-sided CUSUMs, one per output, each for a step of ``shift``
  standard deviations (:class:`~ssme_detect.detect.DetectorBank`);
- ``glr``: the windowed GLR for a step of unknown size and direction in the residual mean
  (:class:`~ssme_detect.detect.GLR`, ``window`` candidate onsets).

The result, :class:`PlantDetector`, is saved in one artefact with the residual it reads and
the fingerprint of the model it was calibrated for; :func:`detect_records` refuses a model
other than that one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.artefact import Fields, read_artefact, write_artefact
from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.detect.bank import DetectorBank
from ssme_detect.detect.base import SequentialDetector
from ssme_detect.detect.calibrate import RateCalibration, calibrate_rate
from ssme_detect.detect.cusum import CUSUM
from ssme_detect.detect.gaussian import GaussianShift
from ssme_detect.detect.glr import GLR
from ssme_detect.detect.mewma import MEWMA
from ssme_detect.detect.store import detector_document, detector_from
from ssme_detect.detect.threshold import NPThreshold
from ssme_detect.workflow.model import RESIDUALS, PlantModel
from ssme_detect.workflow.records import Records

__all__ = [
    "DETECTORS",
    "SCHEMA",
    "PlantDetector",
    "RecordAlarms",
    "calibrate_records",
    "detect_records",
    "load_plant_detector",
    "write_residuals",
]

SCHEMA = "ssme-detect/plant-detector/1"
DETECTORS = ("chi2", "mewma", "cusum", "glr")


@dataclass(frozen=True, eq=False)
class PlantDetector:
    """A detector calibrated on a plant model's residuals.

    Attributes
    ----------
    detector
        The calibrated detector (restarting after each alarm).
    kind
        One of :data:`DETECTORS`.
    residual
        ``"filter"`` or ``"model"`` (:meth:`PlantModel.residuals`).
    model_fingerprint
        :meth:`PlantModel.fingerprint` of the model it was calibrated for.
    calibration
        Target, rate per, allowed and counted alarms, exposure, the scored samples.
    """

    detector: SequentialDetector
    kind: str
    residual: str
    model_fingerprint: str
    calibration: dict[str, Any]

    def save(self, path: str | Path) -> Path:
        """Write it to one artefact file (suffix ``.sdm``), atomically."""
        members = (
            self.detector.members if isinstance(self.detector, DetectorBank) else [self.detector]
        )
        docs, arrays = [], {}
        for i, m in enumerate(members):
            d, a = detector_document(m)
            docs.append(d)
            arrays.update({f"{i}:{k}": np.asarray(v, np.float64) for k, v in a.items()})
        doc = {
            "kind": self.kind,
            "residual": self.residual,
            "model_fingerprint": self.model_fingerprint,
            "calibration": self.calibration,
            "members": docs,
            "bank": isinstance(self.detector, DetectorBank),
        }
        return write_artefact(path, SCHEMA, doc, arrays)


def load_plant_detector(path: str | Path, *, name: str = "--detector") -> PlantDetector:
    """Read a detector written by :meth:`PlantDetector.save`; DataError on anything amiss."""
    doc, arrays = read_artefact(path, SCHEMA, name=name)
    where = repr(str(path))
    f = Fields(doc, arrays, where)
    kind = f.value("kind", str, lambda k: k in DETECTORS, expected=f"one of {list(DETECTORS)}")
    residual = f.value("residual", str, lambda k: k in RESIDUALS, expected="filter or model")
    members = []
    for i, d in enumerate(f.raw("members", list)):
        if not isinstance(d, dict):
            raise DataError(f"{name}: {where} holds a malformed detector member")
        sub = {k[len(f"{i}:") :]: v for k, v in arrays.items() if k.startswith(f"{i}:")}
        members.append(detector_from(d, sub, where))
    if not members:
        raise DataError(f"{name}: {where} holds no detector")
    det: SequentialDetector = DetectorBank(members) if f.value("bank", bool) else members[0]
    return PlantDetector(
        det,
        kind,
        residual,
        f.value("model_fingerprint", str),
        dict(f.raw("calibration", dict)),
    )


def _window(samples: Sequence[int] | None, n: int, mu: int) -> tuple[int, int]:
    if samples is None:
        return mu, n
    first, last = (int(v) for v in samples)
    first = first + n if first < 0 else first
    last = last + n if last <= 0 else min(last, n)
    if not 0 <= first < last <= n:
        raise ConfigError(
            f"--samples must select a range FIRST:LAST of the {n} samples of the records; got "
            f"{describe(samples)}"
        )
    return max(first, mu), last


def _maker(kind: str, cov: np.ndarray, *, lam: float, shift: float, window: int) -> Any:
    p = cov.shape[0]
    if kind == "chi2":
        return lambda h: NPThreshold(cov, 0.5, mode="chi2", threshold=h)
    if kind == "mewma":
        return lambda h: MEWMA(cov, lam, h)
    if kind == "cusum":
        sd = np.sqrt(np.diag(cov))

        def bank(h: float) -> DetectorBank:
            members = []
            for i in range(p):
                nu = np.zeros(p)
                nu[i] = shift * sd[i]
                members.append(CUSUM(GaussianShift(nu, cov), h, two_sided=True))
            return DetectorBank(members)

        return bank
    if kind == "glr":
        return lambda h: GLR(cov, h, window=window)
    raise ConfigError(f"--detector must be one of {', '.join(DETECTORS)}; got {describe(kind)}")


def calibrate_records(
    model: PlantModel,
    records: Records,
    *,
    detector: str = "chi2",
    rate: float = 0.01,
    per: str = "sample",
    samples: Sequence[int] | None = None,
    residual: str = "filter",
    lam: float = 0.2,
    shift: float = 1.0,
    window: int = 20,
) -> PlantDetector:
    """Calibrate a detector on normal records (module notes).

    Parameters
    ----------
    model
        The plant model whose residuals the detector reads.
    records
        Records of normal operation (not those the model was identified on, ideally).
    detector
        One of :data:`DETECTORS`.
    rate, per
        The false-alarm rate: per ``"sample"`` (a probability) or per ``"hour"``.
    samples
        ``(first, last)`` of every record scored (default: from the filter's start-up on).
    residual
        ``"filter"`` (eq. 11) or ``"model"`` (eq. 12).
    lam, shift, window
        The MEWMA's smoothing, the CUSUMs' step in standard deviations, the GLR's window.
    """
    if detector not in DETECTORS:
        raise ConfigError(
            f"--detector must be one of {', '.join(DETECTORS)}; got {describe(detector)}"
        )
    res = model.residuals(records, residual)
    first, last = _window(samples, res.shape[1], model.model.structure.mu)
    scored = res[:, first:last].reshape(-1, res.shape[2])
    scored = scored[~np.isnan(scored).any(axis=1)]
    if scored.shape[0] <= 2 * res.shape[2]:
        raise DataError(
            f"--data: {scored.shape[0]} complete residual samples in the scored range are too few "
            f"to estimate a {res.shape[2]}-channel covariance"
        )
    cov = np.cov(scored.T).reshape(res.shape[2], res.shape[2])
    make = _maker(detector, cov, lam=lam, shift=shift, window=window)
    cal: RateCalibration = calibrate_rate(
        make, res, records.dt, rate, per=per, samples=(first, last)
    )
    info = {
        "target": rate,
        "per": per,
        "samples": [first, last],
        "allowed": cal.allowed,
        "alarms": cal.n_alarms,
        "exposure": cal.exposure,
        "threshold": cal.threshold,
        "runs": list(records.names),
        "lam": lam if detector == "mewma" else None,
        "shift": shift if detector == "cusum" else None,
        "window": window if detector == "glr" else None,
    }
    return PlantDetector(cal.detector, detector, residual, model.fingerprint(), info)


@dataclass(frozen=True)
class RecordAlarms:
    """The alarms of one run (:func:`detect_records`)."""

    name: str
    n_samples: int
    alarms: tuple[int, ...]
    first_alarm: int | None
    alarm_fraction: float

    def to_json(self) -> dict[str, Any]:
        """The JSON of ``ssme-detect detect``'s ``runs`` entries."""
        return {
            "name": self.name,
            "n_samples": self.n_samples,
            "alarms": list(self.alarms),
            "first_alarm": self.first_alarm,
            "alarm_fraction": self.alarm_fraction,
        }


def detect_records(
    model: PlantModel,
    detector: PlantDetector,
    records: Records,
    *,
    samples: Sequence[int] | None = None,
) -> tuple[list[RecordAlarms], np.ndarray]:
    """Run a calibrated detector on test records; the alarms per run and the residuals.

    Alarm indices are sample indices of each record; only alarms in ``samples`` are kept
    (the detector runs from each record's start). ``alarm_fraction`` is the alarms over the
    scored samples of the run.
    """
    if detector.model_fingerprint != model.fingerprint():
        raise DataError(
            "--detector was calibrated for another model (fingerprint "
            f"{detector.model_fingerprint}, this --model has {model.fingerprint()}); "
            "calibrate it on this model"
        )
    res = model.residuals(records, detector.residual)
    first, last = _window(samples, res.shape[1], model.model.structure.mu)
    det = detector.detector
    det.reset()
    out = det.run(res[:, :last])
    runs = []
    for i, name in enumerate(records.names):
        end = min(last, records.lengths[i])
        hits = np.flatnonzero(out.alarm[i, first:end]) + first
        scored = max(end - first, 1)
        runs.append(
            RecordAlarms(
                name=name,
                n_samples=int(records.lengths[i]),
                alarms=tuple(int(k) for k in hits),
                first_alarm=int(hits[0]) if hits.size else None,
                alarm_fraction=float(hits.size / scored),
            )
        )
    return runs, res


def write_residuals(
    folder: str | Path, runs: Sequence[RecordAlarms], residuals: np.ndarray, outputs: Sequence[str]
) -> list[Path]:
    """One CSV per run in ``folder`` (``sample`` and one column per output), atomically."""
    from ssme_detect.core.fileio import atomic_write, ensure_folder

    root = ensure_folder(folder)
    written = []
    header = ",".join(["sample", *outputs])
    for i, run in enumerate(runs):
        block = residuals[i, : run.n_samples]
        table = np.column_stack([np.arange(block.shape[0]), block])

        def write(fh: Any, table: np.ndarray = table) -> None:
            np.savetxt(fh, table, delimiter=",", header=header, comments="", fmt="%.10g")

        written.append(atomic_write(Path(root) / f"{run.name}.csv", write))
    return written
