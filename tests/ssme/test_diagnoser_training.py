"""The diagnosis level in operation: every fault mode, unseen profiles, "unknown", "none".

One diagnoser is trained for the module (about a minute: 150 fault-free runs, 80
training and 40 calibration runs per mode, random profiles, random onsets, default
sensor noise) and tested on fresh draws. Tolerances are binomial standard errors of
the test draws (and of the calibration draw where a threshold was set on one).
"""

from __future__ import annotations

import collections
import dataclasses
import warnings

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.ident.linked import ExtrapolationWarning
from ssme_detect.ssme.diagnoser_training import (
    DiagnoserSettings,
    case_evidence,
    fit_diagnoser,
    train_diagnoser,
)
from ssme_detect.ssme.evidence import component_of
from ssme_detect.ssme.scenarios import DIAGNOSIS_MODES, corner_sweeps, draw_cases, simulate_cases

pytestmark = pytest.mark.slow  # minutes of simulation: make test-fast skips it

DURATION = 16.0
SETTINGS = DiagnoserSettings(n_train=80, n_calibration=40, n_nominal=150, duration=DURATION)
LABELS = [m.label for m in DIAGNOSIS_MODES]


@pytest.fixture(scope="module")
def trained(linked_model):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)  # 109 %: the hull's edge
        diag, train, cal = train_diagnoser(linked_model, SETTINGS)
        test = case_evidence(
            draw_cases(LABELS, 30, seed=77, duration=DURATION),
            linked_model,
            diag.front_end_,
            duration=DURATION,
        )
    return diag, train, cal, test


def test_stuck_valves_at_unseen_angles_on_two_other_profiles(trained, linked_model) -> None:  # type: ignore[no-untyped-def]
    # 10 angles per valve strictly between the paper's training extremes, on two fixed
    # profiles that are neither the paper's nor random ones, onsets random in 1-3 s (not
    # aligned with any window), default sensor noise, two draws each
    diag = trained[0]
    grid = {
        "opov-stuck": list(np.linspace(45.25, 49.75, 10)),
        "fpov-stuck": list(np.linspace(53.4, 59.1, 10)),
    }
    for k, prof in enumerate(corner_sweeps(DURATION)):
        cases = draw_cases(
            ["opov-stuck", "fpov-stuck"], 20, seed=90 + k, duration=DURATION,
            profiles=[prof], magnitudes=grid, onset=(1.0, 3.0),
        )  # fmt: skip
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            ev = case_evidence(cases, linked_model, diag.front_end_, duration=DURATION)
        assert len(ev.evidence) == 40  # every fault binds and is detected in time
        answers = diag.diagnose_evidence(ev.evidence)
        comp = [answers[int(i)].component for i in ev.evidence.records]
        truth = [component_of(lab) for lab in ev.labels]
        right = np.array([a == b for a, b in zip(comp, truth, strict=True)])
        committed = np.array([answers[int(i)].label != "unknown" for i in ev.evidence.records])
        why = collections.Counter(a.label for a in answers)
        # an "unknown" names no part (an abstention); a named part that is wrong is a
        # misdiagnosis. Measured 0.95-1.0 right (0-2 unknown) and no misdiagnosis; the
        # binomial se of 0.95 on 40 windows is 0.034, so the bound sits 2 se below
        assert right.mean() >= 0.88, why
        assert int(np.sum(committed & ~right)) <= 1, why
        # a stuck valve whose command only rose past its angle is, to any observer, also
        # a valve frozen there: the answer names both (the mode or its alternatives)
        in_set = [
            answers[int(i)].label == lab or lab in answers[int(i)].alternatives
            for i, lab in zip(ev.evidence.records, ev.labels, strict=True)
        ]
        assert np.mean(in_set) >= 0.85  # measured 0.95-0.975; binomial se ~0.03 on 40
        # the severity level of the diagnosed valve (the paper's structure); an unknown
        # window is sized as the mode network's nearest mode
        named = [
            c if c is not None else component_of(str(answers[int(i)].nearest))
            for c, i in zip(comp, ev.evidence.records, strict=True)
        ]
        err = []
        for row, (c, mag) in enumerate(zip(named, ev.magnitudes, strict=True)):
            s, _, _ = diag.severity_of(ev.evidence.take(np.array([row])), f"{c}-stuck")
            err.append(abs(s[0] - mag))
        assert np.mean(err) <= 0.5


def test_an_angle_outside_the_training_range_is_flagged_not_clamped(trained, linked_model) -> None:  # type: ignore[no-untyped-def]
    diag = trained[0]
    prof = corner_sweeps(DURATION)[0]
    cases = draw_cases(["opov-stuck"], 4, seed=5, duration=DURATION, profiles=[prof],
                       magnitudes={"opov-stuck": [43.5]}, onset=(1.0, 3.0))  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        ev = case_evidence(cases, linked_model, diag.front_end_, duration=DURATION)
    assert len(ev.evidence) == 4
    s, _, _ = diag.severity_of(ev.evidence, "opov-stuck")
    assert np.all(s < 45.0 - 0.5)  # below the trained range, not clamped to 45
    # beyond the trained deficits the gate may well say "unknown" (and the nearest mode
    # may be the OPOV's drift: a deficit growing as the command climbs); the part named
    # is the OPOV, and whatever stuck angle is reported is flagged and unclamped
    answers = diag.diagnose_evidence(ev.evidence)
    assert all(d.nearest is not None and component_of(d.nearest) == "opov" for d in answers)
    for d in answers:
        if d.label == "unknown" or d.label == "opov-stuck":
            assert d.extrapolation


def test_modes_on_random_profiles(trained) -> None:  # type: ignore[no-untyped-def]
    diag, _, _, test = trained
    answers = diag.diagnose_evidence(test.evidence)
    rows = [answers[int(i)] for i in test.evidence.records]
    exact = np.mean([d.label == lab for d, lab in zip(rows, test.labels, strict=True)])
    in_set = np.mean(
        [d.label == lab or lab in d.alternatives for d, lab in zip(rows, test.labels, strict=True)]
    )
    comp = np.mean(
        [d.component == component_of(lab) for d, lab in zip(rows, test.labels, strict=True)]
    )
    # a valve frozen before its command rose and one stuck at that angle leave the same
    # trace: the exact mode is the weakest answer, the part named the strongest
    assert comp >= 0.97
    assert in_set >= 0.95
    assert exact >= 0.85


def test_severity_intervals_cover_at_their_nominal_rate(trained) -> None:  # type: ignore[no-untyped-def]
    # split conformal per mode: coverage >= 0.9 and < 0.9 + 1/(n_cal + 1) in
    # expectation; the test draw adds its binomial se, the calibration draw its own
    diag, _, cal, test = trained
    hits = []
    for mode in diag.ensembles_:
        rows = np.flatnonzero(np.array(test.labels) == mode)
        _, lo, hi = diag.severity_of(test.evidence.take(rows), mode)
        hits += list((lo <= test.magnitudes[rows]) & (test.magnitudes[rows] <= hi))
    n_cal = min(sum(lab == m for lab in cal.labels) for m in diag.ensembles_)
    cover = float(np.mean(hits))
    se = np.sqrt(0.09 / len(hits) + 0.09 / (n_cal * len(diag.ensembles_)))
    assert 0.9 - 3 * se <= cover <= 0.9 + 1 / (n_cal + 1) + 3 * se


def test_a_withheld_mode_is_unknown_not_a_stuck_valve(trained, linked_model) -> None:  # type: ignore[no-untyped-def]
    diag, train, cal, test = trained
    withheld = "sensor-bias:pc_psia"
    blind = fit_diagnoser(train.without(withheld), cal.without(withheld), diag.front_end_,
                          linked_model)  # fmt: skip
    assert withheld not in blind.modes_
    answers = blind.diagnose_evidence(test.evidence)
    labels = np.array(test.labels)
    got = np.array([answers[int(i)].label for i in test.evidence.records])
    assert np.mean(got[labels == withheld] == "unknown") >= 0.9
    # the gate's price: known modes called unknown at most gate_alpha (+ se)
    known = got[labels != withheld]
    assert np.mean(known == "unknown") <= 0.02 + 3 * np.sqrt(0.02 * 0.98 / known.size)


def test_no_fault_is_none(trained, linked_model) -> None:  # type: ignore[no-untyped-def]
    # the front end's threshold is the 99 % quantile of 150 fault-free maxima: a fresh
    # fault-free run alarms with probability 0.01 (sd 0.008 from the calibration draw)
    diag = trained[0]
    cases = draw_cases(["none"], 100, seed=123, duration=DURATION)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        _, res = simulate_cases(cases, linked_model, duration=DURATION)
    labels = [d.label for d in diag.diagnose(res)]
    assert len(labels) == 100
    p_alarm = 1.0 - labels.count("none") / 100
    assert p_alarm <= 0.01 + 3 * np.sqrt(0.01 * 0.99 * (1 / 150 + 1 / 100))


def test_a_late_alarm_is_pending(trained, linked_model) -> None:  # type: ignore[no-untyped-def]
    diag = trained[0]
    cases = draw_cases(["sensor-bias:pc_psia"], 2, seed=9, duration=DURATION,
                       magnitudes={"sensor-bias:pc_psia": [60.0]}, onset=(14.0, 15.0))  # fmt: skip
    _, res = simulate_cases(cases, linked_model, duration=DURATION)
    for d in diag.diagnose(res):
        assert d.label == "pending"
        assert d.alarm >= 14.0 / 0.04
        assert d.severity is None


def test_fitting_is_deterministic_for_a_seed(trained, linked_model) -> None:  # type: ignore[no-untyped-def]
    # small networks (a tenth of the default epochs): determinism does not depend on
    # their size, and three default fits would take minutes
    diag, train, cal, test = trained
    small = {"epochs": 150, "n_members": 2}
    fits = [fit_diagnoser(train, cal, diag.front_end_, linked_model, seed=s, **small)
            for s in (3, 3, 4)]  # fmt: skip
    a, b, other = (f.diagnose_evidence(test.evidence) for f in fits)
    assert [x.activations for x in a] == [x.activations for x in b]
    assert [x.interval for x in a] == [x.interval for x in b]
    # and the seed is what decides: another one gives other networks
    assert [x.activations for x in a] != [x.activations for x in other]


def test_bad_use_is_a_clear_error(trained) -> None:  # type: ignore[no-untyped-def]
    from ssme_detect.ssme.diagnoser import FaultDiagnoser

    diag, train, cal, test = trained
    with pytest.raises(ConfigError, match="not fitted yet"):
        FaultDiagnoser().diagnose_evidence(test.evidence)
    with pytest.raises(ConfigError, match="trained mode with a magnitude"):
        diag.severity_of(test.evidence, "opov-sticky")
    with pytest.raises(ConfigError, match="res must be EngineResiduals"):
        diag.diagnose(np.zeros((2, 100, 4)))  # type: ignore[arg-type]
    with pytest.raises(DataError, match="one entry per window"):
        FaultDiagnoser().fit(
            train.evidence, train.labels[:-1], train.magnitudes, cal.evidence, cal.labels,
            cal.magnitudes, front_end=diag.front_end_, linked=diag.linked_,
        )  # fmt: skip
    with pytest.raises(ConfigError, match="n_train must be a positive integer"):
        DiagnoserSettings(n_train=0)


def test_save_and_load_give_the_same_diagnoses(trained, tmp_path, reencode) -> None:  # type: ignore[no-untyped-def]
    from ssme_detect.ssme.diagnoser_store import SCHEMA, load_diagnoser, save_diagnoser

    diag, _, _, test = trained
    f = save_diagnoser(diag, tmp_path / "diag.sdm")
    assert [p.name for p in tmp_path.iterdir()] == ["diag.sdm"]  # the linked model is inside
    back = load_diagnoser(f)
    a = diag.diagnose_evidence(test.evidence)
    b = back.diagnose_evidence(test.evidence)
    assert [(x.label, x.severity, x.interval) for x in a] == [
        (x.label, x.severity, x.interval) for x in b
    ]
    np.testing.assert_array_equal(back.linked_.coef, diag.linked_.coef)
    blob = bytearray(f.read_bytes())
    blob[-1] ^= 1
    f.write_bytes(bytes(blob))
    with pytest.raises(DataError, match="does not match the SHA-256"):
        load_diagnoser(f)
    with pytest.raises(ConfigError, match=r"ending in \.sdm"):
        save_diagnoser(diag, tmp_path / "diag.json")

    # the embedded linked model is verified on its own too: a digest recomputed over the
    # outer file does not make a changed inner model acceptable
    def damage_linked(doc, arrays):  # type: ignore[no-untyped-def]
        inner = arrays["linked.artefact"]
        inner[len(inner) // 2] ^= 1

    f = save_diagnoser(diag, tmp_path / "again.sdm")
    reencode(f, SCHEMA, damage_linked)
    with pytest.raises(DataError, match=r"the linked model in .* does not match the SHA-256"):
        load_diagnoser(f)


def test_default_diagnoser_is_trained_once_then_read_from_the_cache(
    trained, monkeypatch, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    import ssme_detect.ssme.diagnoser_training as mod

    diag, train, cal, test = trained
    calls = []

    def fake_train(linked, settings, progress=None):  # type: ignore[no-untyped-def]
        calls.append(settings)
        return diag, train, cal

    import ssme_detect.ssme.engine_residuals

    monkeypatch.setenv("SSME_DETECT_CACHE", str(tmp_path))
    monkeypatch.setattr(mod, "train_diagnoser", fake_train)
    monkeypatch.setattr(
        ssme_detect.ssme.engine_residuals, "default_linked_model", lambda **_: diag.linked_
    )
    first = mod.default_diagnoser(SETTINGS)
    second = mod.default_diagnoser(SETTINGS)
    assert len(calls) == 1  # the second came from the cache
    assert first is diag
    assert second is not diag
    a = [(d.label, d.severity) for d in second.diagnose_evidence(test.evidence)]
    assert a == [(d.label, d.severity) for d in diag.diagnose_evidence(test.evidence)]


def test_diagnose_command_names_each_fault(trained, monkeypatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    import ssme_detect.ssme.diagnoser_training as mod
    from ssme_detect.cli import main

    monkeypatch.setattr(mod, "default_diagnoser", lambda **_: trained[0])
    out = tmp_path / "d.json"
    argv = ["diagnose", "--fault", "opov-stuck:47@2", "--fault", "sensor-bias:pc_psia:45@3",
            "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    runs = json.loads(out.read_text())["runs"]
    assert [r["fault"] for r in runs] == ["none", "opov-stuck:47@2", "sensor-bias:pc_psia:45@3"]
    assert runs[0]["diagnosis"] == "none"
    assert runs[1]["diagnosis"] in ("opov-stuck", "opov-frozen")
    assert runs[2]["diagnosis"] == "sensor-bias:pc_psia"
    assert abs(runs[2]["severity"] - 45.0) < 5.0  # psia; noise 6 psia
    assert main(["diagnose", "--fault", "opov-sticky:47"]) == 2  # a clear error, no training


def test_dropouts_leave_the_diagnosis_standing(trained, linked_model) -> None:  # type: ignore[no-untyped-def]
    # 1 % of the residual samples lost (sensor dropouts, NaN): they get zero weight in
    # the alarm, the onset, the deficits and the features
    diag = trained[0]
    prof = corner_sweeps(DURATION)[1]
    cases = draw_cases(["opov-stuck", "fpov-stuck", "sensor-bias:pc_psia"], 3, seed=11,
                       duration=DURATION, profiles=[prof], onset=(1.0, 3.0))  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        _, res = simulate_cases(cases, linked_model, duration=DURATION)
    rng = np.random.default_rng(12)
    holes = rng.random(res.dy2.shape[:2]) < 0.01
    dy2 = res.dy2.copy()
    dy2[holes] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        clean = diag.diagnose(res)
        lossy = diag.diagnose(dataclasses.replace(res, dy2=dy2))
    assert [d.component for d in lossy] == [d.component for d in clean]
    tol = {"deg": 0.2, "psia": 1.0}  # a tenth of the grid's bound; a sixth of Pc's sigma
    for a, b in zip(clean, lossy, strict=True):
        assert a.severity is not None
        assert b.severity is not None
        assert abs(a.severity - b.severity) < tol[a.unit]
