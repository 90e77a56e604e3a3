r"""The SSME pipeline between its stages: the linked model, and engine runs to residuals.

:func:`default_linked_model` returns the linked model of the default identification
(from the on-disk cache, or identified and cached on first use, about 30 s).
:func:`engine_residuals` turns engine runs into the paper's residuals, driven by the
valve *commands* (a stuck valve is the difference between what the command should
produce and what the engine does) and scheduled on the requested power and mixture
ratio of the run's profile:

.. math::
    \delta y_1(n) = y(n) - C x_f(n) \quad (11), \qquad
    \delta y_2(n) = y(n) - C_m x_m(n) \quad (12).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from ssme_detect.core.data import Run, RunBatch
from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.engine.plant import PAPER_OUTPUTS
from ssme_detect.engine.profiles import CommandHistory, RequestProfile
from ssme_detect.engine.simulate import ProfileLike, resolve_profile
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.residuals.generators import StateSpaceModel, StateVariableFilter
from ssme_detect.ssme.identification import INPUTS, IdentificationSettings

__all__ = [
    "LINKED_CODE",
    "EngineResiduals",
    "default_linked_model",
    "engine_residuals",
    "schedule_of",
]

LINKED_CODE = "ssme_detect.ssme.identification"
"""The module whose code (and what it imports) keys the linked model's cache entries."""


def default_linked_model(
    settings: IdentificationSettings | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> LinkedModel:
    """The linked model for ``settings`` (the defaults if None): shipped, cached, or identified.

    Keyed by the settings and the code of the identification
    (:func:`~ssme_detect.core.cache.cached`); the default one ships with the package. The
    entry is the same one ``ssme-detect identify`` writes.
    """
    from ssme_detect.core.cache import cached
    from ssme_detect.engine import EngineModel
    from ssme_detect.ssme.identification import identify_linked

    s = settings if settings is not None else IdentificationSettings()
    if not isinstance(s, IdentificationSettings):
        raise ConfigError(f"settings must be an IdentificationSettings; got {describe(settings)}")
    return cached(
        "linked", s.to_dict(), code=LINKED_CODE,
        build=lambda: identify_linked(s, EngineModel(), progress=progress),
        load=LinkedModel.load, save=lambda m, p: m.save(p), say=progress,
    )  # fmt: skip


def schedule_of(profile: RequestProfile | CommandHistory, t_s: np.ndarray) -> np.ndarray:
    """Schedule ``(n_samples, 2)``: requested power [% RPL] and MR at times ``t_s``."""
    if isinstance(profile, CommandHistory):
        raise ConfigError(
            "a command-history replay has no requested power and MR; pass the "
            "RequestProfile that produced it as profile"
        )
    power, mr = profile.at(np.asarray(t_s, dtype=np.float64))
    return np.stack([power, mr], axis=-1)


@dataclass(frozen=True, eq=False)
class EngineResiduals:
    """Residuals of engine runs, time-first ``(n_runs, n_samples, 4)``.

    Channels are :data:`~ssme_detect.engine.plant.PAPER_OUTPUTS` (Pc, MR, HPFTP and
    HPOTP speeds), in their units.
    """

    t_s: np.ndarray
    dy1: np.ndarray
    dy2: np.ndarray
    u: np.ndarray
    y: np.ndarray
    r: np.ndarray
    outputs: tuple[str, ...] = PAPER_OUTPUTS

    def channel(self, name: str) -> int:
        """Index of output ``name``."""
        if name not in self.outputs:
            raise ConfigError(f"name must be one of {list(self.outputs)}; got {describe(name)}")
        return self.outputs.index(name)


def engine_residuals(
    runs: Run | RunBatch | Sequence[Run],
    linked: LinkedModel,
    profile: ProfileLike | Sequence[ProfileLike] | None = None,
) -> EngineResiduals:
    """Residuals (11) and (12) of the linked model on measured engine runs.

    Parameters
    ----------
    runs
        One run or a batch on the same time grid (the measured outputs, with sensor
        noise if the runs have it, and the valve commands).
    linked
        The linked model (:func:`default_linked_model`).
    profile
        The requested-power profile the runs flew, or one per run (a list); by default
        the one named in the first run's metadata (``paper``, ``flight``; ``steady``
        needs a profile object).
    """
    if isinstance(runs, Run):
        batch = RunBatch.from_runs([runs])
    elif isinstance(runs, RunBatch):
        batch = runs
    else:
        try:
            batch = RunBatch.from_runs(list(runs))
        except (TypeError, AttributeError):
            raise DataError(
                f"runs must be a Run, a RunBatch or a list of runs; got {describe(runs)}"
            ) from None
    if not isinstance(linked, LinkedModel):
        raise ConfigError(f"linked must be a LinkedModel; got {describe(linked)}")
    first = batch[0]
    if profile is None:
        name = first.meta.get("profile")
        if name not in ("paper", "flight"):
            raise ConfigError(
                f"profile is needed: the runs' metadata names profile {name!r}, which "
                "cannot be rebuilt from its name (pass the RequestProfile)"
            )
        profile = name
    t = first.t_s
    n_runs = len(batch)
    if isinstance(profile, list | tuple):
        if len(profile) != n_runs:
            raise ConfigError(
                f"profile must be one profile or one per run ({n_runs}); got {len(profile)}"
            )
        r = np.stack([schedule_of(resolve_profile(p), t) for p in profile])
    else:
        r1 = schedule_of(resolve_profile(cast(ProfileLike, profile)), t)
        r = np.broadcast_to(r1, (n_runs, *r1.shape)).copy()
    u = batch.select(list(INPUTS))
    y = batch.select(list(PAPER_OUTPUTS))
    dy1 = StateVariableFilter(linked).run(u, y, r).residual
    dy2 = StateSpaceModel(linked).run(u, y, r).residual
    return EngineResiduals(t, dy1, dy2, u, y, r)
