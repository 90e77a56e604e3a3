"""`ssme-detect identify` end to end, against the issue's contract and accuracy targets.

Targets (issue #3), on the validation profile, which is not used in fitting:
- linked state-space model (free run, eqs. 9-10): NRMSE <= 0.03 on Pc, MR, HPFT and HPOT speed;
- linked filter (eqs. 7-8): NRMSE <= 0.01, and at most half the persistence predictor's;
- the linked model beats the best global linear (N4SID) model.
NRMSE = RMS error / range of the output over the profile. The run is deterministic
(noise-free engine, seeded excitation), so these are exact comparisons, not statistics.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from ssme_detect.engine.plant import PAPER_OUTPUTS
from ssme_detect.ident.linked import LinkedModel

pytestmark = pytest.mark.slow  # minutes of simulation: make test-fast skips it


@pytest.fixture(scope="module")
def run(identify_run: tuple[dict[str, Any], Path]) -> tuple[dict[str, Any], Path]:
    return identify_run


def test_contract(run: tuple[dict[str, Any], Path]) -> None:
    out, d = run
    assert out["n_point_models"] == 25
    for kind in ("filter", "model", "global_linear", "persistence"):
        assert set(out["nrmse"][kind]) == set(PAPER_OUTPUTS)
    assert len(out["indices"]) == 4
    assert out["provenance"]["config_hash"]
    model = LinkedModel.load(d / "model.sdm")
    assert model.structure.indices == tuple(out["indices"])
    assert out["model_file"] == str(d / "model.sdm")
    assert all(Path(f).is_file() for f in out["figures"])


def test_the_data_select_the_indices_and_mu1_is_compared(run: tuple[dict[str, Any], Path]) -> None:
    out, _ = run
    assert out["indices"] == out["selected_indices"]
    # the paper's structure is fitted side by side and scored on the same profile
    assert out["comparison"]["indices"] == [1, 1, 1, 1]
    assert set(out["comparison"]["nrmse"]["model"]) == set(PAPER_OUTPUTS)


@pytest.mark.parametrize("output", PAPER_OUTPUTS)
def test_linked_model_free_run_within_3_percent(
    run: tuple[dict[str, Any], Path], output: str
) -> None:
    assert run[0]["nrmse"]["model"][output] <= 0.03


@pytest.mark.parametrize("output", PAPER_OUTPUTS)
def test_filter_within_1_percent(run: tuple[dict[str, Any], Path], output: str) -> None:
    assert run[0]["nrmse"]["filter"][output] <= 0.01


@pytest.mark.parametrize(
    "output",
    PAPER_OUTPUTS,
)
def test_filter_beats_half_of_persistence(run: tuple[dict[str, Any], Path], output: str) -> None:
    v = run[0]["nrmse"]
    assert v["filter"][output] <= 0.5 * v["persistence"][output]


def test_excitation_covers_the_operating_deviations(run: tuple[dict[str, Any], Path]) -> None:
    out, _ = run
    # the PRBS amplitude must cover how far the controller's commands stray from trim
    assert out["excitation_amplitude_deg"] >= max(out["tuning_command_deviation_deg"])


def test_linked_model_beats_the_global_linear_model(run: tuple[dict[str, Any], Path]) -> None:
    v = run[0]["nrmse"]
    for output in PAPER_OUTPUTS:
        assert v["model"][output] < v["global_linear"][output]


def test_docs_show_this_run(run: tuple[dict[str, Any], Path]) -> None:
    import sys

    root = Path(__file__).resolve().parents[2]
    sys.path.insert(0, str(root / "scripts"))
    import docs_tables

    text = docs_tables.IDENT_DOC.read_text()
    assert docs_tables.render_identification(text, run[0]) == text, (
        "docs/identification.md is stale: run python scripts/docs_tables.py --write"
    )
