r"""Downstream: what the diagnosed correction does for the detector and the classifier.

The detectors and the classifier learn from the simulator. :func:`downstream_study`
measures, in the paper's setting (the ``paper`` profile's valve commands replayed open
loop, residuals :math:`\delta y_2` of eq. (12) of the linked model in Pc and MR, stuck
OPOV / FPOV faults), what a hidden unmodelled effect costs them on "real" data and how
much of it the gap tool's correction wins back:

1. "real" runs are made with the hidden effect inside the engine
   (:mod:`~ssme_detect.gap.hidden`) plus sensor noise: fault-free runs for the gap
   diagnosis, other fault-free runs for false alarms, and stuck-valve runs (valve
   alternating, stuck angle uniform in the paper's training range) for the classifier;
2. :func:`~ssme_detect.gap.diagnose_gap` on the first fault-free runs, with the nominal
   engine to re-run, gives the answer (effect, channel, parameter);
3. *before*: the detector (the Neyman-Pearson :math:`\chi^2` test on
   :math:`\delta y_2`, threshold from simulated fault-free residuals at false-alarm
   probability ``alpha`` per sample, :meth:`~ssme_detect.detect.NPThreshold.from_samples`)
   and the two-level classifier (:class:`~ssme_detect.classify.TwoLevelClassifier`,
   the paper's six faults plus interpolated severities) are designed on the nominal
   simulator; *after*: on the simulator with the answer's effect added
   (:meth:`~ssme_detect.gap.verdict.Attribution.corrected`). Both are scored on the
   same real runs: false alarms per sample on the fault-free ones, valve accuracy and
   severity error on the faulted ones.

The simulated training and design runs see the same noise law and the same command
histories as the real ones; only the effect differs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ssme_detect.core.validate import check_seed
from ssme_detect.engine.channels import COMMAND_INPUTS
from ssme_detect.engine.sensors import DEFAULT_NOISE
from ssme_detect.gap.hidden import HiddenEffect, hidden_outputs

__all__ = ["DEFAULT_STUDY", "downstream_study"]

INPUTS = COMMAND_INPUTS
OUTPUTS = ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")
#: The hidden effects of the study in docs/gap.md: a sensor, an actuator and a process one.
DEFAULT_STUDY: tuple[HiddenEffect, ...] = (
    HiddenEffect("sensor-lag", "pc_psia", 0.15),
    HiddenEffect("actuator-lag", "fpov_cmd_deg", 0.1),
    HiddenEffect("turbine-efficiency", "engine", 0.01),
)


def _spec(valve: str, sev: float) -> str:
    return f"{valve}-stuck:{sev!r}"


def downstream_study(
    hidden: HiddenEffect,
    *,
    seed: int = 0,
    n_diagnose: int = 6,
    n_false_alarm: int = 10,
    n_test: int = 40,
    n_design: int = 20,
    n_interpolated: int = 12,
    alpha: float = 0.01,
    linked: Any = None,
) -> dict[str, Any]:
    """Before and after the gap tool's correction, for one hidden effect (see the module
    notes). Returns the diagnosis' answer, the detector's false-alarm probability per
    sample (design ``alpha``) and the classifier's valve accuracy and severity MAE
    [deg], before and after."""
    from ssme_detect.core.intake import RealRuns
    from ssme_detect.detect import NPThreshold
    from ssme_detect.engine import simulate
    from ssme_detect.engine.simulate import resolve_profile
    from ssme_detect.gap.diagnosis import diagnose_gap
    from ssme_detect.gap.simulators import EngineSimulator
    from ssme_detect.residuals.generators import StateSpaceModel
    from ssme_detect.ssme.classifier import PAPER_VALVES, paper_classifier, paper_windows
    from ssme_detect.ssme.engine_residuals import default_linked_model, schedule_of
    from ssme_detect.ssme.reproduce import interpolated_faults, stuck_test_faults

    check_seed("seed", seed)
    lm = linked if linked is not None else default_linked_model()
    rng = np.random.default_rng([seed, 31])
    base = simulate("paper", noise="none", seed=None)
    u1 = base.select(list(INPUTS))
    t = base.t_s
    dt = float(t[1] - t[0])
    sched = schedule_of(resolve_profile("paper"), t)
    sigma = np.array([DEFAULT_NOISE[c] for c in OUTPUTS])
    ssm = StateSpaceModel(lm)

    def rep(n: int) -> np.ndarray:
        return np.repeat(u1[None], n, axis=0)

    def noisy(y: np.ndarray) -> np.ndarray:
        return y + sigma * rng.standard_normal(y.shape)

    def windows(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = np.broadcast_to(sched, (y.shape[0], *sched.shape)).copy()
        dy2 = ssm.run(rep(y.shape[0]), y, r).residual
        return dy2[..., OUTPUTS.index("pc_psia")], dy2[..., OUTPUTS.index("mr")]

    def real(n: int, faults: Sequence[str] = ()) -> np.ndarray:
        return noisy(hidden_outputs(rep(n), OUTPUTS, dt, hidden, list(sigma), rng, faults))

    # 1-2: diagnose the gap on fault-free real runs with the nominal engine
    nominal = EngineSimulator(dt, OUTPUTS, INPUTS)
    runs = RealRuns(tuple(f"run{i}" for i in range(n_diagnose)), t, rep(n_diagnose),
                    real(n_diagnose), INPUTS, OUTPUTS)  # fmt: skip
    res = diagnose_gap(runs, simulator=nominal, engine=True, pairs=False,
                       noise_var={c: DEFAULT_NOISE[c] ** 2 for c in OUTPUTS})  # fmt: skip
    att = res.attribution

    def simulated(
        faults: Sequence[tuple[str, float]] | None, n: int, corrected: bool
    ) -> np.ndarray:
        specs = [None] * n if faults is None else [_spec(v, s) for v, s in faults]
        out = []
        for spec in specs:
            sim = EngineSimulator(dt, OUTPUTS, INPUTS, faults=() if spec is None else (spec,))
            y = sim(rep(1))
            if corrected:
                y = att.corrected(rep(1), y, dt, sim)
            out.append(y[0])
        return noisy(np.stack(out))

    # 3: the same real runs for before and after
    ff_pc, ff_mr = windows(real(n_false_alarm))
    tests = stuck_test_faults(n_test, rng)
    t_pc = np.empty((n_test, t.size))
    t_mr = np.empty_like(t_pc)
    for i, (v, s) in enumerate(tests):
        t_pc[i], t_mr[i] = (w[0] for w in windows(real(1, (_spec(v, s),))))
    train = interpolated_faults(rng, n_interpolated)
    valves = np.array([v for v, _ in train])
    sev = np.array([s for _, s in train])
    t_valve = np.array([v for v, _ in tests])
    t_sev = np.array([s for _, s in tests])
    out: dict[str, Any] = {
        "hidden": {"effect": hidden.effect, "channel": hidden.channel, "theta": hidden.theta},
        "answer": res.how_much.get("answer"),
        "verdict": att.verdict,
        "alpha_per_sample": alpha,
    }
    for tag, corrected in (("before", False), ("after", True)):
        d_pc, d_mr = windows(simulated(None, n_design, corrected))
        det = NPThreshold.from_samples(np.stack([d_pc, d_mr], axis=-1), alpha)
        far = float(det.run(np.stack([ff_pc, ff_mr], axis=-1)).alarm.mean())
        tr_pc, tr_mr = windows(simulated(list(train), len(train), corrected))
        clf = paper_classifier(seed=seed, severity_targets="interpolated")
        clf.fit(paper_windows(tr_pc, tr_mr), valves, sev)
        pred = clf.predict(paper_windows(t_pc, t_mr))
        ok = pred == t_valve
        err = []
        for v in PAPER_VALVES:
            sel = ok & (t_valve == v)
            if sel.any():
                e = clf.predict_severity(paper_windows(t_pc[sel], t_mr[sel]), v)
                err += list(np.abs(e.mean - t_sev[sel]))
        out[tag] = {
            "false_alarm_per_sample": far,
            "classifier_accuracy": float(ok.mean()),
            "severity_mae_deg": float(np.mean(err)) if err else None,
        }
    return out
