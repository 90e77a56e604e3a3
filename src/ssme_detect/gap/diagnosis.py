r"""The gap diagnosis end to end: where, which, how much.

:func:`diagnose_gap` takes real runs (:func:`~ssme_detect.core.intake.read_runs`) and
either paired simulated runs with the same inputs (aligned to the real ones by their
inputs, :mod:`~ssme_detect.gap.align`) or a simulator it can re-run
(:mod:`~ssme_detect.gap.simulators`). It reports

1. *where*: NRMSE per channel, per run, per steady and transient segment, per level
   and amplitude of every channel, coherence per frequency band, the model-error
   model's significant bands, whiteness and input cross-correlation, and the grouping
   that concentrates the gap, in one sentence (:mod:`~ssme_detect.gap.where`,
   :mod:`~ssme_detect.gap.bands`, :mod:`~ssme_detect.gap.model_error`,
   :mod:`~ssme_detect.gap.localise`);
2. *which*: the ranked candidates and the verdict (:mod:`~ssme_detect.gap.attribution`),
   fitted on calibration runs;
3. *how much*: NRMSE before and after on held-out runs (split by run: every
   ``heldout_every``-th run, at least one), the shrink ratio, the held-out residual's
   whiteness before and after the correction, and the false-alarm rate of a detector
   designed on the simulator (:mod:`~ssme_detect.gap.how_much`);
4. when no named effect explains the gap: the significant partial corrections
   (``partial``) and a description of what is left, its class and how far a correction
   of that class shrinks it on the held-out runs (``description``,
   :mod:`~ssme_detect.gap.describe`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ssme_detect.core.dictlike import DeprecatedDictAccess
from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.intake import RealRuns
from ssme_detect.core.plant import Plant
from ssme_detect.gap.align import align_runs, run_length
from ssme_detect.gap.attribution import attribute
from ssme_detect.gap.bands import FLOOR_DB, band_coherence, bands_for, input_power, welch_nperseg
from ssme_detect.gap.candidate import candidates
from ssme_detect.gap.describe import describe_leftover
from ssme_detect.gap.how_much import how_much
from ssme_detect.gap.localise import localise
from ssme_detect.gap.model_error import ModelErrorModel, fit_model_error
from ssme_detect.gap.simulators import Simulator, plant_simulator
from ssme_detect.gap.verdict import Attribution
from ssme_detect.gap.where import (
    amplitude_nrmse,
    channel_nrmse,
    correlations,
    region_nrmse,
    run_nrmse,
    segment_nrmse,
)

__all__ = ["BANDS_HZ", "GapResult", "GapWhere", "diagnose_gap"]

#: Fewest valid samples in the longest run (25 correlation lags, 25 FIR taps, and more).
MIN_SAMPLES = 76
#: The coherence summary's bands [Hz] of 0.3 at 25 Hz. Kept for one release: the bands are
#: now set by the sampling rate (:func:`~ssme_detect.gap.bands.bands_for`).
BANDS_HZ: tuple[tuple[float, float], ...] = ((0.0, 0.3), (0.3, 1.0), (1.0, 3.0), (3.0, 12.5))


@dataclass(frozen=True, eq=False)
class GapWhere(DeprecatedDictAccess):
    """Where the gap lies (the first part of :func:`diagnose_gap`'s answer).

    Attributes
    ----------
    alignment
        How the runs were paired: the lag per run [s] (0 for a re-simulated model), and for
        paired files the input correlation, whether the lag was dated and the lengths.
    channels
        NRMSE of the simulator per output channel, all runs.
    worst_channel
        The output of the largest NRMSE.
    segments
        The runs cut into steady and transient segments, with the NRMSE of each kind
        (:func:`~ssme_detect.gap.where.segment_nrmse`).
    regions
        Per output that defines the operating regions, its quantile bins with the NRMSE
        in each (:func:`~ssme_detect.gap.where.region_nrmse`).
    coherence
        Coherence of the error with each input, per frequency band (bands set by the
        sampling rate, NaN where the input has no power: :mod:`~ssme_detect.gap.bands`).
    model_error
        The FIR model-error model: share of the error it explains per output and the
        frequencies where it is significant (and the input has power), per output/input
        pair.
    whiteness
        Auto- and cross-correlations of the error (:func:`~ssme_detect.gap.where.correlations`).
    runs
        Per run: its share of the samples and the NRMSE per output (on the channel's
        overall scale).
    levels, amplitudes
        Per channel (outputs and inputs): quantile bins of its level and of its local
        amplitude (the RMS excursion about its median over 2 % of the run), with the NRMSE
        per output in each (:func:`~ssme_detect.gap.where.amplitude_nrmse`).
    localisation
        Where the gap lies in one sentence, and every grouping's excess share
        (:func:`~ssme_detect.gap.localise.localise`).
    """

    alignment: dict[str, Any]
    channels: dict[str, float]
    worst_channel: str
    segments: dict[str, Any]
    regions: dict[str, list[dict[str, Any]]]
    coherence: dict[str, Any]
    model_error: dict[str, Any]
    whiteness: dict[str, Any]
    runs: dict[str, Any] = field(default_factory=dict)
    levels: dict[str, Any] = field(default_factory=dict)
    amplitudes: dict[str, Any] = field(default_factory=dict)
    localisation: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The ``where`` block of the gap's JSON."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def _as_dict(self) -> dict[str, Any]:
        return self.to_dict()


@dataclass(frozen=True, eq=False)
class GapResult:
    """What :func:`diagnose_gap` found; :meth:`to_dict` is the JSON of ``ssme-detect gap``."""

    where: GapWhere
    attribution: Attribution
    model_error: ModelErrorModel
    residual: np.ndarray = field(repr=False)
    t_s: np.ndarray = field(repr=False)
    outputs: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()
    heldout: list[str] = field(default_factory=list)
    how_much: dict[str, Any] = field(default_factory=dict)
    description: dict[str, Any] | None = None

    @property
    def partial(self) -> list[dict[str, Any]]:
        """The significant named corrections that do not explain the whole gap, each with
        its held-out shrink and the share of the gap it leaves."""
        return [
            {"effect": f.effect, "channel": f.channel, "params": f.params,
             "evidence": f.evidence, "shrink_ratio": f.shrink_ratio, "leftover": f.leftover}
            for f in self.attribution.ranking
            if f.significant and not f.adequate
        ]  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """The contract: where, ranking, verdict, verdict_channel, tied (and more)."""
        a = self.attribution
        return {
            "where": self.where.to_dict(),
            "ranking": [f.to_dict() for f in a.ranking],
            "verdict": a.verdict,
            "verdict_channel": a.verdict_channel,
            "partial": self.partial,
            "description": self.description,
            "tied": a.tied,
            "pair": a.pair,
            "untested": a.untested,
            "heldout_runs": self.heldout,
            "how_much": self.how_much,
        }


def _split(
    names: Sequence[str], every: int, heldout: Sequence[str] | str | None = None
) -> tuple[list[int], list[int]]:
    """Calibration and held-out run indices: ``heldout`` names or a glob pattern, else every
    ``every``-th run in name order (the last one when there are fewer)."""
    import fnmatch

    n = len(names)
    if n < 2:
        raise DataError(
            f"the gap diagnosis needs at least 2 runs (calibration and held-out); got {n}"
        )
    if heldout is None:
        held = list(range(every - 1, n, every)) or [n - 1]
    elif isinstance(heldout, str) and any(c in heldout for c in "*?["):
        held = [i for i, name in enumerate(names) if fnmatch.fnmatchcase(name, heldout)]
        if not held:
            raise ConfigError(
                f"heldout: the pattern {heldout!r} matches none of the runs {list(names)}"
            )
    else:
        wanted = [heldout] if isinstance(heldout, str) else list(heldout)
        unknown = [w for w in wanted if w not in names]
        if unknown:
            raise ConfigError(f"heldout names runs {unknown} that are not among {list(names)}")
        held = sorted({names.index(w) for w in wanted})
    if len(held) == n:
        raise ConfigError(
            f"heldout leaves no run to calibrate on: it takes all {n} runs {list(names)}"
        )
    cal = [i for i in range(n) if i not in held]
    return cal, held


def _refuse_constant(real: RealRuns) -> None:
    """Inputs that never move cannot excite a model error; outputs that never move have no
    range to normalise the gap by. Both are refused by name instead of failing deep inside
    the model-error fit."""

    def flat(x: np.ndarray) -> bool:
        ok = x[np.isfinite(x)]
        return ok.size == 0 or bool(np.ptp(ok) <= 1e-12 * max(1.0, float(np.abs(ok).max())))

    still_in = [c for j, c in enumerate(real.inputs) if flat(real.u[..., j])]
    if len(still_in) == len(real.inputs):
        raise DataError(
            f"the inputs {list(still_in)} are constant in every run: the gap's model-error and "
            "input-correlation tests need at least one input that moves"
        )
    still_out = [c for j, c in enumerate(real.outputs) if flat(real.y[..., j])]
    if still_out:
        raise DataError(
            f"the outputs {still_out} are constant in every real run: there is no range to "
            "measure their gap against; leave them out of the outputs"
        )


def diagnose_gap(
    real: RealRuns,
    *,
    sim: RealRuns | None = None,
    simulator: Simulator | Plant | None = None,
    engine: bool = False,
    noise_var: Mapping[str, float] | None = None,
    region: str | None = None,
    heldout_every: int = 3,
    heldout: Sequence[str] | str | None = None,
    exclude: Sequence[str] = (),
    max_lag_s: float = 1.0,
    pairs: bool = True,
    n_grid: int = 21,
    max_leftover: float = 0.2,
    leftover_z: float = 3.0,
) -> GapResult:
    """Diagnose the gap between ``real`` and the simulator (see the module notes).

    Parameters
    ----------
    real
        The real runs.
    sim, simulator
        Paired simulated runs, or a simulator to re-run (one of the two): a callable
        ``u (R, N, m) -> y (R, N, p)`` or any :class:`~ssme_detect.core.plant.Plant` (an
        identified :class:`~ssme_detect.workflow.model.PlantModel` too) whose inputs,
        outputs and sample interval are the runs' (:func:`plant_simulator`).
    engine
        Whether ``simulator`` is the engine model (process effects can then be tested).
    noise_var
        Known sensor noise variance per output (enables the ``noise`` candidate).
    region
        The output whose quantile bins define the operating regions (by default Pc and MR
        where the runs have them, else the first output).
    heldout_every
        Every this-many-th run (in name order) is held out, unless ``heldout`` says which.
    heldout
        The held-out runs: their names, or one glob pattern (``"run1*"``).
    exclude
        Effects left out of the library (for leave-one-effect-out checks).
    max_lag_s
        Largest time offset the alignment of paired runs searches.
    pairs
        Run the greedy search for a second effect.
    n_grid
        Grid points of each candidate's parameter search before the Brent refinement.
    max_leftover, leftover_z
        When a candidate explains the gap: it leaves at most this share of the held-out
        gap's excess over the noise (or its own smaller tolerance: 0.05 for
        ``sensor-lag``, none for the exact forms ``sensor-bias``, ``sensor-gain`` and
        ``delay``), or a leftover within this many noise standard deviations (for the
        exact forms, on the calibration runs too; :mod:`~ssme_detect.gap.attribution`).
    """
    if (sim is None) == (simulator is None):
        raise ConfigError("give exactly one of sim (paired runs) or simulator (a model to re-run)")
    if isinstance(simulator, Plant):
        if engine:
            raise ConfigError(
                "engine=True tests process effects inside the engine model "
                "(gap.simulators.EngineSimulator); a Plant is re-run as it is: give engine=False"
            )
        simulator = plant_simulator(simulator, real)
    if not (isinstance(max_leftover, int | float) and 0 < max_leftover <= 1):
        raise ConfigError(f"max_leftover must be in (0, 1]; got {describe(max_leftover)}")
    if not (isinstance(leftover_z, int | float) and leftover_z > 0):
        raise ConfigError(f"leftover_z must be > 0; got {describe(leftover_z)}")
    if not isinstance(n_grid, int) or n_grid < 3:
        raise ConfigError(f"n_grid must be an integer >= 3; got {describe(n_grid)}")
    if not isinstance(heldout_every, int) or heldout_every < 2:
        raise ConfigError(f"heldout_every must be an integer >= 2; got {describe(heldout_every)}")
    for k, v in (noise_var or {}).items():
        if k not in real.outputs:
            raise ConfigError(
                f"noise_var keys must be outputs among {list(real.outputs)}; got {describe(k)}"
            )
        if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
            raise ConfigError(f"noise_var[{k!r}] must be a finite variance > 0; got {describe(v)}")
    if region is not None and region not in real.outputs:
        raise ConfigError(
            f"region must be an output among {list(real.outputs)}; got {describe(region)}"
        )
    n_valid = np.isfinite(real.y).all(axis=2).sum(axis=1)
    if int(n_valid.max()) < MIN_SAMPLES:
        raise DataError(
            f"runs must hold at least {MIN_SAMPLES} valid samples ({MIN_SAMPLES * real.dt:g} s at "
            f"{real.dt:g} s) for the correlation lags and the model-error taps; the longest "
            f"has {int(n_valid.max())}"
        )
    empty = [o for j, o in enumerate(real.outputs) if not np.isfinite(real.y[..., j]).any()]
    if empty:
        raise DataError(f"output columns {empty} hold no valid sample in any run")
    _refuse_constant(real)
    cal, held = _split(real.names, heldout_every, heldout)  # before any work
    from ssme_detect.core.progress import stage

    where: dict[str, Any] = {}
    stage("where: channels, segments, operating regions and bands")
    if sim is not None:
        al = align_runs(real, sim, max_lag_s=max_lag_s)
        y_sim = al.sim.y
        where["alignment"] = {
            "lag_s": al.lag_s.tolist(),
            "input_correlation": al.peak.tolist(),
            "dated": al.dated.tolist(),
            "samples": [[run_length(real, i), run_length(sim, i)] for i in range(real.n_runs)],
        }
    elif simulator is not None:
        y_sim = np.asarray(simulator(real.u), dtype=np.float64)
        if y_sim.shape != real.y.shape:
            raise DataError(f"the simulator returned {y_sim.shape}; expected {real.y.shape}")
        where["alignment"] = {
            "lag_s": [0.0] * real.n_runs,
            "note": "re-simulated from the real inputs",
        }
    e = real.y - y_sim
    nrmse = channel_nrmse(real.y, y_sim)
    where["channels"] = dict(zip(real.outputs, nrmse.tolist(), strict=True))
    where["worst_channel"] = real.outputs[int(np.nanargmax(nrmse))]
    where["segments"] = segment_nrmse(real.y, y_sim, real.u, real.dt)
    # operating regions: quantile bins of the named output, or of Pc and of MR (the
    # quantities the SSME's operating point is set by), or of the first output
    if region is not None:
        names = [region]
    else:
        names = [c for c in ("pc_psia", "mr") if c in real.outputs] or [real.outputs[0]]
    where["regions"] = {
        name: region_nrmse(real.y, y_sim, real.y[..., real.outputs.index(name)])["bins"]
        for name in names
    }
    valid = np.isfinite(real.y).all(axis=2)
    where["runs"] = {
        name: {"fraction": float(valid[i].sum() / max(valid.sum(), 1)), "nrmse": v.tolist()}
        for i, (name, v) in enumerate(zip(real.names, run_nrmse(real.y, y_sim), strict=True))
    }
    channels = {**{o: real.y[..., j] for j, o in enumerate(real.outputs)},
                **{c: real.u[..., q] for q, c in enumerate(real.inputs)}}  # fmt: skip
    moving = {c: v for c, v in channels.items() if np.nanmax(v) > np.nanmin(v)}
    where["levels"] = {c: region_nrmse(real.y, y_sim, v) for c, v in moving.items()}
    where["amplitudes"] = {c: amplitude_nrmse(real.y, y_sim, v) for c, v in moving.items()}
    bands = bands_for(real.dt)
    nperseg = welch_nperseg(int(n_valid.min()))
    coh = band_coherence(e, real.u, real.dt, bands, nperseg=nperseg, floor_db=FLOOR_DB)
    where["coherence"] = {
        "bands_hz": [list(b) for b in bands],
        "nperseg": nperseg,
        "masked_below_db": FLOOR_DB,
        "by_output_input": {
            f"{o}/{i}": coh[:, j, q].tolist()
            for j, o in enumerate(real.outputs)
            for q, i in enumerate(real.inputs)
        },
    }
    stage("where: the model-error model and the residual's whiteness")
    mem = fit_model_error(e, real.u, real.dt)
    f_w, db = input_power(real.u, real.dt, nperseg)
    powered = np.stack(
        [np.interp(mem.freq_hz, f_w, db[:, q]) >= -FLOOR_DB for q in range(len(real.inputs))]
    )  # (m, F): where each input has power
    sig = mem.significant() & powered[None]
    where["model_error"] = {
        "explained": dict(zip(real.outputs, mem.explained.tolist(), strict=True)),
        "masked_below_db": FLOOR_DB,
        "significant_hz": {
            f"{o}/{i}": [float(f) for f, s in zip(mem.freq_hz, sig[j, q], strict=True) if s]
            for j, o in enumerate(real.outputs)
            for q, i in enumerate(real.inputs)
        },
    }
    where["whiteness"] = correlations(e, real.u)
    where["localisation"] = localise(where, real.outputs, real.names)

    # feedback effects can run: the simulator feeds back through its state-space form
    loops = callable(getattr(simulator, "feedback", None)) and (
        getattr(simulator, "state_space", None) is not None
    )
    cands, untested = candidates(
        real.inputs, real.outputs, resimulate=simulator is not None, engine=engine,
        exclude=exclude, feedback=loops,
    )  # fmt: skip
    nv = None
    if noise_var is not None:
        nv = {real.outputs.index(k): float(v) for k, v in noise_var.items() if k in real.outputs}
    att = attribute(
        (real.y[cal], real.u[cal], y_sim[cal]),
        (real.y[held], real.u[held], y_sim[held]),
        cands,
        real.dt,
        noise_var=nv,
        simulate=simulator,
        untested=untested,
        pairs=pairs,
        n_grid=n_grid,
        max_leftover=max_leftover,
        leftover_z=leftover_z,
    )
    stage("how much: held-out runs before and after the correction")
    much = how_much(
        att,
        (real.y[held], real.u[held], y_sim[held]),
        real.outputs,
        real.dt,
        noise_var=noise_var,
        simulate=simulator,
    )
    description = None
    if att.verdict == "unexplained":
        stage("what is left: its class, and a correction of that class on held-out runs")
        description = describe_leftover(
            (real.y[cal], real.u[cal], y_sim[cal]),
            (real.y[held], real.u[held], y_sim[held]),
            real.outputs.index(where["worst_channel"]),
            where,
        )
    return GapResult(GapWhere(**where), att, mem, e, real.t_s, real.outputs, real.inputs,
                     [real.names[i] for i in held], much, description)  # fmt: skip
