"""Your own plant from its records: identify a model, calibrate detectors, detect.

The generic stages composed for a user's data, with no engine in sight:

- :mod:`~ssme_detect.workflow.records`: a folder of CSV or Parquet files, one per run, any
  column names, the sample interval taken from the data (:func:`read_records`).
- :mod:`~ssme_detect.workflow.model`: an alpha-canonical model of the plant, stable, with
  its channel names, one file (:func:`identify_records`, :class:`PlantModel`).
- :mod:`~ssme_detect.workflow.detection`: a detector (chi-square, MEWMA, CUSUM bank, GLR)
  calibrated on normal records to a false-alarm rate per sample or per hour, run on test
  records (:func:`calibrate_records`, :func:`detect_records`).

The command line's ``identify --data``, ``calibrate`` and ``detect`` are these functions.
"""

from ssme_detect.workflow.detection import (
    DETECTORS,
    PlantDetector,
    RecordAlarms,
    calibrate_records,
    detect_records,
    load_plant_detector,
)
from ssme_detect.workflow.model import (
    PlantModel,
    identify_plant,
    identify_records,
    load_plant_model,
)
from ssme_detect.workflow.records import Records, read_records

__all__ = [
    "DETECTORS",
    "PlantDetector",
    "PlantModel",
    "RecordAlarms",
    "Records",
    "calibrate_records",
    "detect_records",
    "identify_plant",
    "identify_records",
    "load_plant_detector",
    "load_plant_model",
    "read_records",
]
