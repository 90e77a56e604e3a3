"""The monitor sample by sample equals the batch pipeline, on a plant that is not the SSME.

Silverbox (real measurements, 610 Hz): nothing here is the SSME's interval, channels or
noise. Every property is exact (the same recursion in both), so the comparisons are
equalities, not tolerances.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.monitor import (
    Monitor,
    Sample,
    SamplePolicy,
    load_checkpoint,
    plant_chain,
    save_checkpoint,
)
from ssme_detect.monitor.chain import Chain
from ssme_detect.workflow import load_plant_detector, load_plant_model


def _chain(silverbox: dict[str, Path]) -> Chain:
    return plant_chain(
        load_plant_model(silverbox["model"]), load_plant_detector(silverbox["detector"])
    )


def _record(path: Path, n: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    df = pd.read_csv(path)
    df = df if n is None else df.iloc[:n]
    return df["t_s"].to_numpy(), df[["force_v"]].to_numpy(), df[["displacement_v"]].to_numpy()


def _samples(t: np.ndarray, u: np.ndarray, y: np.ndarray, engine: str = "0") -> list[Sample]:
    return [Sample(engine, float(t[k]), u[k], y[k], np.zeros(0)) for k in range(t.size)]


def _alarms(events: list, engine: str = "0") -> list[int]:  # type: ignore[type-arg]
    return [e.sample for e in events if e.kind == "alarm" and e.engine == engine]


def test_sample_by_sample_equals_the_batch_pipeline(silverbox: dict[str, Path]) -> None:
    chain = _chain(silverbox)
    t, u, y = _record(silverbox["arrow"])
    batch = chain.batch(t, u, y)
    mon = Monitor(chain)
    events = []
    for smp in _samples(t, u, y):
        events += mon.push(smp)
    alarms = _alarms(events)
    assert alarms == list(np.flatnonzero(batch.alarm))
    assert len(alarms) > 20  # the arrow's high-amplitude end alarms: the test is not empty
    # the residual the detector saw, sample for sample (the ring keeps the last ones)
    rows = mon._rows
    ring = rows.a["ring_r"][0, rows.positions(t.size - rows.ring, t.size - 1), 0]
    np.testing.assert_array_equal(ring, batch.residual[t.size - rows.ring :, 0])


def test_the_alarms_are_those_of_ssme_detect_detect(silverbox: dict[str, Path]) -> None:
    from ssme_detect.workflow import detect_records

    model, det = load_plant_model(silverbox["model"]), load_plant_detector(silverbox["detector"])
    recs = model.read_records(silverbox["arrow"].parent)  # the records on the model's grid
    (runs, _res) = detect_records(model, det, recs)
    t = np.arange(recs.u.shape[1]) * recs.dt
    mon = Monitor(_chain(silverbox))
    events = []
    for smp in _samples(t, recs.u[0], recs.y[0]):
        events += mon.push(smp)
    assert _alarms(events) == list(runs[0].alarms)


def test_a_fleet_stepped_together_equals_each_stream_alone(silverbox: dict[str, Path]) -> None:
    chain = _chain(silverbox)
    ta, ua, ya = _record(silverbox["arrow"], 1500)
    tb, ub, yb = _record(silverbox["normal"], 1500)
    fleet = Monitor(chain)
    events = []
    a, b = _samples(ta, ua, ya, "a"), _samples(tb, ub, yb, "b")
    for k in range(1500):  # both engines in one tick, the second one joining late
        events += fleet.push_many([a[k], b[k - 300]] if k >= 300 else [a[k]])
    events += fleet.push_many(b[1200:])
    assert _alarms(events, "a") == list(np.flatnonzero(chain.batch(ta, ua, ya).alarm))
    assert _alarms(events, "b") == list(np.flatnonzero(chain.batch(tb, ub, yb).alarm))


def test_a_missing_sample_is_held_and_skipped_as_the_batch_skips_a_dropout(
    silverbox: dict[str, Path],
) -> None:
    chain = _chain(silverbox)
    t, u, y = _record(silverbox["arrow"], 800)
    gone = [300, 301, 302, 500]
    mon = Monitor(chain)
    events = []
    for smp in _samples(t, u, y):
        if round((smp.t_s - t[0]) / chain.dt) not in gone:
            events += mon.push(smp)
    gaps = [e for e in events if e.kind == "gap"]
    assert [(e.sample, e.detail["missing"]) for e in gaps] == [(300, 3), (500, 1)]
    uu, yy = u.copy(), y.copy()
    uu[gone], yy[gone] = np.nan, np.nan
    assert _alarms(events) == list(np.flatnonzero(chain.batch(t, uu, yy).alarm))


def test_duplicates_old_samples_and_missing_values_are_reported_not_fatal(
    silverbox: dict[str, Path],
) -> None:
    chain = _chain(silverbox)
    t, u, y = _record(silverbox["arrow"], 400)
    s = _samples(t, u, y)
    mon = Monitor(chain)
    events = []
    for k, smp in enumerate(s):
        events += mon.push(smp)
        if k == 100:
            events += mon.push(smp)  # sent twice
        if k == 200:
            events += mon.push(s[150])  # an old one
    kinds = [e.kind for e in events]
    assert kinds.count("duplicate") == 1
    assert kinds.count("out_of_order") == 1
    assert _alarms(events) == list(np.flatnonzero(chain.batch(t, u, y).alarm))
    # a value that is not there: held, the residual skipped, as the batch does with NaN
    mon2, yy = Monitor(chain), y.copy()
    yy[120] = np.nan
    ev2 = []
    for smp in _samples(t, u, yy):
        ev2 += mon2.push(smp)
    (miss,) = [e for e in ev2 if e.kind == "missing_value"]
    assert miss.sample == 120
    assert miss.detail["channels"] == ["displacement_v"]
    assert _alarms(ev2) == list(np.flatnonzero(chain.batch(t, u, yy).alarm))


def test_a_long_gap_restarts_the_stream(silverbox: dict[str, Path]) -> None:
    chain = _chain(silverbox)
    t, u, y = _record(silverbox["arrow"], 1200)
    mon = Monitor(chain, policy=SamplePolicy(max_gap=5))
    events = []
    for smp in _samples(t[:500], u[:500], y[:500]) + _samples(t[510:], u[510:], y[510:]):
        events += mon.push(smp)
    (restart,) = [e for e in events if e.kind == "restart"]
    assert restart.sample == 510
    assert restart.detail["missing"] == 10
    after = [a - 510 for a in _alarms(events) if a >= 510]
    assert after == list(np.flatnonzero(chain.batch(t[510:], u[510:], y[510:]).alarm))


def test_a_late_sample_is_processed_and_reported(silverbox: dict[str, Path]) -> None:
    chain = _chain(silverbox)
    t, u, y = _record(silverbox["arrow"], 50)
    mon = Monitor(chain, policy=SamplePolicy(late_after=0.5))
    events = []
    for k, smp in enumerate(_samples(t, u, y)):
        events += mon.push(smp, arrival=100.0 + (t[k] - t[0]) + (2.0 if k == 30 else 0.0))
    (late,) = [e for e in events if e.kind == "late"]
    assert late.sample == 30
    assert late.detail["late_s"] == pytest.approx(2.0, abs=1e-9)


def test_a_checkpoint_resumes_without_losing_an_alarm(
    silverbox: dict[str, Path], tmp_path: Path
) -> None:
    chain = _chain(silverbox)
    t, u, y = _record(silverbox["arrow"])
    s = _samples(t, u, y)
    full = []
    whole = Monitor(chain)
    for smp in s:
        full += whole.push(smp)
    first = Monitor(chain)
    part = []
    for smp in s[:1234]:
        part += first.push(smp)
    path = save_checkpoint(first, tmp_path / "mon.ckpt")
    again = load_checkpoint(path, chain)
    rest = []
    for smp in s:  # the source starts over from its beginning
        rest += again.push(smp)
    (resumed,) = [e for e in rest if e.kind == "resumed"]
    assert resumed.sample == 1234
    assert resumed.detail["already_seen"] == 1234
    assert _alarms(part) + _alarms(rest) == _alarms(full)
    assert not [e for e in rest if e.kind in ("duplicate", "out_of_order")]


def _checkpointed(chain: Chain, silverbox: dict[str, Path], path: Path) -> Path:
    """The checkpoint of a monitor that has seen the arrow's first 100 samples."""
    t, u, y = _record(silverbox["arrow"], 100)
    mon = Monitor(chain)
    for smp in _samples(t, u, y):
        mon.push(smp)
    return save_checkpoint(mon, path)


def test_a_checkpoint_of_another_chain_or_damaged_is_refused(
    silverbox: dict[str, Path], tmp_path: Path
) -> None:
    from ssme_detect.detect import GLR

    chain = _chain(silverbox)
    path = _checkpointed(chain, silverbox, tmp_path / "mon.ckpt")
    other = Chain(
        chain.generator, GLR(np.eye(1), 30.0), chain.inputs, chain.outputs, chain.dt,
        fingerprint="another",
    )  # fmt: skip
    with pytest.raises(DataError, match="checkpoint of another chain"):
        load_checkpoint(path, other)
    blob = bytearray(path.read_bytes())
    blob[-5] ^= 0xFF
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(bytes(blob))
    with pytest.raises(DataError, match=r"bad\.ckpt"):
        load_checkpoint(bad, chain)


def test_bad_arguments_name_themselves(silverbox: dict[str, Path]) -> None:
    chain = _chain(silverbox)
    with pytest.raises(ConfigError, match="chain must be a Chain"):
        Monitor("chain")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="max_gap"):
        SamplePolicy(max_gap=-1)
    with pytest.raises(ConfigError, match="late_after"):
        SamplePolicy(late_after=math.nan)
    mon = Monitor(chain)
    with pytest.raises(ConfigError, match="a sample must carry 1 inputs"):
        mon.push(Sample("0", 0.0, np.zeros(2), np.zeros(1), np.zeros(0)))
    with pytest.raises(ConfigError, match="engine must be one of"):
        mon.status("nobody")


def test_the_policy_places_a_sample_by_its_time() -> None:
    pol = SamplePolicy(max_gap=2)
    assert pol.place(1.0, 1.0, 0.1) == ("duplicate", 0)
    assert pol.place(1.04, 1.0, 0.1) == ("duplicate", 0)  # within half an interval
    assert pol.place(0.9, 1.0, 0.1) == ("out_of_order", 0)
    assert pol.place(1.1, 1.0, 0.1) == ("next", 0)
    assert pol.place(1.3, 1.0, 0.1) == ("gap", 2)
    assert pol.place(1.4, 1.0, 0.1) == ("restart", 3)
    assert pol.lateness(10.0, 0.0, 9.0, 0.0) is None  # on time
    assert SamplePolicy(late_after=0.5).lateness(10.0, 0.0, 9.0, 0.0) == pytest.approx(1.0)


def test_a_checkpoint_edited_behind_its_digest_is_refused_by_name(
    silverbox: dict[str, Path], tmp_path: Path, reencode: Any
) -> None:
    from ssme_detect.monitor.checkpoint import SCHEMA

    chain = _chain(silverbox)
    path = _checkpointed(chain, silverbox, tmp_path / "mon.ckpt")

    def shrink(doc: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        arrays["x"] = arrays["x"][:, :1]

    reencode(path, SCHEMA, shrink)
    with pytest.raises(DataError, match=r"mon\.ckpt.*array 'x' must be \(1, 3\); got \(1, 1\)"):
        load_checkpoint(path, chain)
