"""What every stage stands on, and nothing of any engine.

- :mod:`~ssme_detect.core.errors`: the package's exception types;
  :mod:`~ssme_detect.core.validate`: argument checks whose messages name the argument.
- :mod:`~ssme_detect.core.data`: :class:`Run` / :class:`RunBatch`, time-first records with
  named, unit-carrying channels.
- :mod:`~ssme_detect.core.plant`: the :class:`Plant` protocol (input histories to output
  histories, with names and units) that identification, the benchmark and the gap tool take.
- :mod:`~ssme_detect.core.fileio`, :mod:`~ssme_detect.core.outputs`,
  :mod:`~ssme_detect.core.artefact`: atomic, verified files; a command's outputs committed
  together or not at all; one format for every saved object.
- :mod:`~ssme_detect.core.fingerprint`, :mod:`~ssme_detect.core.cache`: results cached under
  a key of their settings and of the code that made them.
- :mod:`~ssme_detect.core.progress`: long steps reported to whoever listens.
"""

from ssme_detect.core.data import Run, RunBatch
from ssme_detect.core.errors import (
    ConfigError,
    DataError,
    FaultSpecError,
    SimulationError,
    SSMEDetectError,
)
from ssme_detect.core.plant import Plant

__all__ = [
    "ConfigError",
    "DataError",
    "FaultSpecError",
    "Plant",
    "Run",
    "RunBatch",
    "SSMEDetectError",
    "SimulationError",
]
