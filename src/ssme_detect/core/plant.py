"""The ``Plant`` protocol: any process that maps input histories to output histories.

Identification takes a :class:`Plant` (:func:`ssme_detect.workflow.identify_plant` runs its
experiments on it; :func:`~ssme_detect.workflow.identify_records` takes records of any plant
instead), and the sim-to-real gap tool re-runs one as its simulator
(:func:`~ssme_detect.gap.diagnosis.diagnose_gap` with ``simulator=plant``; ``ssme-detect gap
--model plant:FILE`` for a saved model). The SSME engine is a plant
(:class:`~ssme_detect.engine.plant.SSMEPlant`), and so is a model identified from records
(:class:`~ssme_detect.workflow.model.PlantModel`). The benchmark on injected sensor and
actuator faults takes one too (:func:`~ssme_detect.bench.plant_benchmark.plant_benchmark`);
the stuck-valve campaign is the SSME's. A plant has named inputs and outputs with units, a
sample interval, and a ``simulate`` method that maps an input array to an output array, time-first:

* one run: ``u`` of shape ``(n_samples, n_inputs)`` -> ``y`` ``(n_samples, n_outputs)``;
* a batch: ``(n_runs, n_samples, n_inputs)`` -> ``(n_runs, n_samples, n_outputs)``.

Inputs are held constant over each sample (zero-order hold). ``y[k]`` is the output at
``t = k dt``, before ``u[k]`` has had any effect (a strictly proper plant), and the plant
starts from the steady state of ``u[0]``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Plant"]


@runtime_checkable
class Plant(Protocol):
    """A sampled process with named inputs and outputs."""

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the input channels."""
        ...

    @property
    def input_units(self) -> tuple[str, ...]:
        """Units of the input channels."""
        ...

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the output channels."""
        ...

    @property
    def output_units(self) -> tuple[str, ...]:
        """Units of the output channels."""
        ...

    @property
    def dt(self) -> float:
        """Sample interval [s]."""
        ...

    def simulate(
        self, u: np.ndarray, *, rng: np.random.Generator | int | None = None
    ) -> np.ndarray:
        """Outputs for inputs ``u`` (one run or a batch, time-first)."""
        ...
