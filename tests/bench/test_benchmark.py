"""The benchmark end to end: its contract, determinism, and the same result on Dask."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from ssme_detect.bench.benchmark import run_benchmark
from ssme_detect.bench.campaign import CampaignSettings
from ssme_detect.bench.results import BenchmarkResult
from ssme_detect.cli import main
from ssme_detect.core.errors import ConfigError

pytestmark = pytest.mark.slow  # minutes of simulation: make test-fast skips it

TINY = CampaignSettings(
    name="tiny",
    profiles=("paper", "steady:104"),
    stuck_deficits_deg=(0.1, 1.0),
    other_modes=("hpft-efficiency", "sensor-bias:pc_psia"),
    duration_s=8.0,
    onset_range_s=(2.0, 4.0),
    horizon_s=4.0,
    nominal_hours=3.0,
    calibration_hours=3.0,
    n_isolation=4,
)
CONTRACT = ("far_per_hour", "median_delay_s", "p95_delay_s", "missed_rate", "auc",
            "bound_delay_s", "delay_to_bound")  # fmt: skip


def _strip(doc: dict) -> dict:  # type: ignore[type-arg]
    return {k: v for k, v in doc.items() if k != "wall_s"}


@pytest.fixture(scope="module")
def tiny_result() -> BenchmarkResult:
    return run_benchmark(TINY, n_jobs=1)


@pytest.fixture(scope="module")
def tiny(tiny_result: BenchmarkResult) -> dict:  # type: ignore[type-arg]
    return tiny_result.to_dict()


@pytest.fixture
def same_isolation(tiny_result: BenchmarkResult, monkeypatch: pytest.MonkeyPatch) -> None:
    """The isolation part runs in the calling process, whatever the scheduler (it is not
    what the scheduler tests compare): reuse the fixture's instead of training again."""
    from ssme_detect.bench import benchmark

    monkeypatch.setattr(benchmark, "isolation_benchmark", lambda *a, **k: tiny_result.isolation)


def test_every_detector_reports_the_contract(tiny: dict) -> None:  # type: ignore[type-arg]
    names = set(tiny["detectors"])
    for test in ("np", "chi2", "cusum", "sprt", "glr"):
        for src in ("dy1", "dy2", "kalman", "dy2c"):
            assert f"{test}/{src}" in names
    assert {"redline", "cmd-vs-pos"} <= names
    for d in tiny["detectors"].values():
        assert set(CONTRACT) <= set(d)
        assert 0.0 <= d["missed_rate"] <= 1.0
        # the rate and its Garwood 95 % interval follow from the count and the engine-hours
        # (exact Poisson limits: chi2 quantiles of 2k and 2k + 2 degrees of freedom, halved)
        k, hours = d["false_alarms"], tiny["engine_hours"]
        assert d["far_per_hour"] == pytest.approx(k / hours)
        lo, hi = d["far_ci_per_hour"]
        assert lo == pytest.approx(0.5 * chi2.ppf(0.025, 2 * k) / hours if k else 0.0)
        assert hi == pytest.approx(0.5 * chi2.ppf(0.975, 2 * k + 2) / hours)
        if d["delay_to_bound"] is not None:
            assert d["bound_delay_s"] is not None
        # once per firing: never more than the restarted count; the calibration count at
        # the threshold never above the allowed one
        assert d["false_alarms"] <= d["restarted_alarms"]
        ((c, allowed),) = d["calibration_alarms"].values()
        assert c <= allowed == math.floor(TINY.target_per_hour * TINY.calibration_hours)
    # the valve positions are noise-free: cmd-vs-pos is deterministic on fault-free runs,
    # so whole conditions drop out at once and its threshold cannot reach the target
    ((c, allowed),) = tiny["detectors"]["cmd-vs-pos"]["calibration_alarms"].values()
    assert c < allowed
    assert tiny["n_scenarios"] == len(TINY.conditions()) * 6
    assert tiny["engine_hours"] >= TINY.nominal_hours - 1e-9
    assert set(tiny["isolation"]["confusion"]) == {"labels", "matrix"}
    m = np.array(tiny["isolation"]["confusion"]["matrix"])
    assert m.sum() == TINY.n_isolation


def test_large_faults_are_caught_and_the_oracle_bounds_the_delays(tiny: dict) -> None:  # type: ignore[type-arg]
    # a 1 deg deficit moves Pc by several sigma at once: every model-based test catches it
    for name in ("chi2/dy2", "glr/dy2", "np/kalman"):
        big = tiny["detectors"][name]["by_severity"]["stuck:1deg"]
        assert big["missed_rate"] == 0.0
    o = tiny["oracle"]
    assert o["missed_rate"] <= min(d["missed_rate"] for d in tiny["detectors"].values())
    # the oracle knows signature and timing: on the replays (nominal commands, so the
    # outputs carry all the information) no output-reading detector beats it on shared runs
    ratios = [
        d["by_mode"]["stuck/replay"]["delay_to_bound"]
        for name, d in tiny["detectors"].items()
        if name != "cmd-vs-pos" and d["by_mode"]["stuck/replay"]["delay_to_bound"] is not None
    ]
    assert len(ratios) >= 10
    assert min(ratios) >= 1.0


def test_the_decomposition_splits_the_distance_to_the_oracle(tiny: dict) -> None:  # type: ignore[type-arg]
    """Issue 19: per loop and deficit, the oracle, the chi-square test on the exact
    residual (a reference) and on the linked model's, each over the same binding runs."""
    from ssme_detect.bench.detectors import REFERENCES
    from ssme_detect.bench.report import best_detector, decomposition_table

    assert set(REFERENCES) <= set(tiny["detectors"])
    conds = tiny["oracle"]["by_condition"]
    assert set(conds) == {f"{m}:{d:g}deg" for m in ("replay", "closed") for d in (0.1, 1.0)}
    profs = tiny["oracle"]["by_profile"]
    assert set(profs) == {f"{m}:{p}" for m in ("replay", "closed") for p in TINY.profiles}
    for name in ("chi2/oracle", "cusum/oracle", "glr/oracle", "chi2/dy2"):
        for key, ref in (("by_condition", conds), ("by_profile", profs)):
            by = tiny["detectors"][name][key]
            assert set(by) == set(ref)
            for k, g in by.items():
                assert g["n"] == ref[k]["n"]  # the same runs in every column
    # the runs of each loop add up to the loop's own group, by deficit and by profile
    for loop in ("replay", "closed"):
        want = tiny["oracle"]["by_mode"][f"stuck/{loop}"]["n"]
        for groups in (conds, profs):
            assert sum(g["n"] for k, g in groups.items() if k.startswith(loop + ":")) == want
    # a reference that knows the exact trajectory but not the signature's course does
    # not detect more than the oracle, which knows both (over the loop's runs: the
    # oracle is the bound at the same false-alarm rate)
    for loop in ("replay", "closed"):
        o = tiny["oracle"]["by_mode"][f"stuck/{loop}"]["missed_rate"]
        for name in ("cusum/oracle", "glr/oracle"):
            assert tiny["detectors"][name]["by_mode"][f"stuck/{loop}"]["missed_rate"] >= o
    best = best_detector(tiny)
    assert best is not None
    assert best not in REFERENCES
    table = decomposition_table(tiny)
    assert "| replay:0.1deg |" in table
    assert "`chi2/oracle`" in table
    assert "`cusum/oracle`" in table
    assert f"Best detector: `{best}`" in table
    by_profile = decomposition_table(tiny, by="profile")
    assert f"| replay:{TINY.profiles[0]} |" in by_profile
    with pytest.raises(ConfigError, match="by must be 'condition' or 'profile'; got 'mode'"):
        decomposition_table(tiny, by="mode")


@pytest.mark.usefixtures("same_isolation")
def test_results_do_not_depend_on_the_number_of_workers(tiny: dict) -> None:  # type: ignore[type-arg]
    again = run_benchmark(TINY, n_jobs=2).to_dict()
    assert _strip(again) == _strip(tiny)


@pytest.mark.usefixtures("same_isolation")
def test_the_same_campaign_on_a_dask_local_cluster(tiny: dict) -> None:  # type: ignore[type-arg]
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        doc = run_benchmark(TINY, scheduler=client).to_dict()
    assert _strip(doc) == _strip(tiny)


def test_bad_scheduler() -> None:
    with pytest.raises(ConfigError, match="scheduler"):
        run_benchmark(TINY, scheduler="local:0")
    with pytest.raises(ConfigError, match="scheduler must be 'local:N'"):
        run_benchmark(TINY, scheduler="udp://x")
    with pytest.raises(ConfigError, match="n_jobs must be"):
        run_benchmark(TINY, n_jobs=0)
    with pytest.raises(ConfigError, match="settings must be a CampaignSettings"):
        run_benchmark({"name": "quick"})  # type: ignore[arg-type]


def test_cli_quick_contract(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # the command's contract on the tiny campaign (the quick one takes minutes; the
    # pipeline is the same): --quick asks CampaignSettings.quick for its campaign
    monkeypatch.setattr(CampaignSettings, "quick", classmethod(lambda cls, seed=0: TINY))
    out, rep = tmp_path / "b.json", tmp_path / "report"
    assert main(["benchmark", "--quick", "--json", str(out), "--report", str(rep)]) == 0
    # issue 16: the progress bars went to stdout, mixed with the table
    stdout, stderr = capsys.readouterr()
    assert stdout.startswith("Campaign `tiny` (seed 0)")  # the Markdown report, nothing else
    assert "simulate:" not in stdout
    for stage in ("simulate: 0/", "calibrate: ", "evaluate: "):
        assert stage in stderr, stderr
    doc = json.loads(out.read_text())
    for key in ("detectors", "isolation", "severity", "n_scenarios", "engine_hours"):
        assert key in doc
    assert doc["engine_hours"] >= TINY.nominal_hours
    for name in ("cusum/dy2", "glr/kalman", "redline", "cmd-vs-pos"):
        d = doc["detectors"][name]
        assert set(CONTRACT) <= set(d)
        # calibrated at 1/h on other seeds (at most 3 of them in 3 h): the count on 3 h
        # averages 4, and 12 or more (4/h) has a chance of about 2 % per detector (Monte
        # Carlo of the threshold's order statistic and the count); far beyond it would
        # mean a broken calibration (the campaign is seeded: this draw is fixed)
        assert d["far_per_hour"] < 4.0
    assert "mae_deg" in doc["severity"]
    assert {"accuracy", "confusion"} <= set(doc["isolation"])
    for f in ("benchmark.md", "roc.png", "delay_vs_severity.png"):
        assert (rep / f).stat().st_size > 0
    assert "| `cusum/dy2` |" in (rep / "benchmark.md").read_text()
    assert not math.isnan(doc["detectors"]["chi2/dy2"]["auc"])


def test_cli_refuses_a_file_as_report_folder(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "x"
    f.write_text("keep")
    assert main(["benchmark", "--report", str(f), "--json", str(tmp_path / "b.json")]) == 2
    err = capsys.readouterr().err
    assert "--report: " in err
    assert "is a file; expected a folder" in err
    assert f.read_text() == "keep"
    assert not (tmp_path / "b.json").exists()
