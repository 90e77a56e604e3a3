"""The monitor's chain for your own plant: a saved plant model and a detector calibrated on it.

``ssme-detect identify --data`` saves a :class:`~ssme_detect.workflow.PlantModel` and
``ssme-detect calibrate`` a :class:`~ssme_detect.workflow.PlantDetector` tied to it by the
model's fingerprint; :func:`plant_chain` joins them. The residual is the one the detector
was calibrated on (eq. 11 or 12), NaN over the filter's :math:`\\mu` samples of start-up,
and a missing output is filled with the model's operating point, as
:meth:`~ssme_detect.workflow.PlantModel.residuals` does, so the monitor's alarms are those
of ``ssme-detect detect`` on the same record.
"""

from __future__ import annotations

import numpy as np

from ssme_detect.core.errors import DataError
from ssme_detect.monitor.chain import Chain
from ssme_detect.residuals.generators import StateSpaceModel, StateVariableFilter
from ssme_detect.workflow.detection import PlantDetector
from ssme_detect.workflow.model import PlantModel

__all__ = ["plant_chain"]


def plant_chain(model: PlantModel, detector: PlantDetector) -> Chain:
    """The chain of ``model``'s residual and ``detector`` (module docstring)."""
    if detector.model_fingerprint != model.fingerprint():
        raise DataError(
            "--detector was calibrated for another model (fingerprint "
            f"{detector.model_fingerprint}, this --model has {model.fingerprint()}); "
            "calibrate it on this model"
        )
    gen = (
        StateVariableFilter(model.model)
        if detector.residual == "filter"
        else StateSpaceModel(model.model)
    )
    det = detector.detector
    det.reset()
    return Chain(
        gen,
        det,
        model.inputs,
        model.outputs,
        model.dt,
        startup=model.model.structure.mu,
        output_fill=np.asarray(model.model.operating_point[0], dtype=np.float64),
        fingerprint=f"plant:{model.fingerprint()}:{detector.kind}:{detector.calibration.get('threshold')}",
    )
