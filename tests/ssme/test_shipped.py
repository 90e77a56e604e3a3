"""The models shipped with the package are the ones the current code makes.

They are keyed by a fingerprint of the code that makes them (``ssme_detect.core.fingerprint``),
so a stale file is never *used*; these tests make a stale file *fail*, so that ``make
demo`` keeps its first-run time. When they fail, run

    .venv/bin/python scripts/make_shipped_models.py

and commit ``src/ssme_detect/shipped/``.
"""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.cache import SHIPPED, cache_key
from ssme_detect.core.fingerprint import code_fingerprint, module_closure
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.ssme.diagnoser_training import DIAGNOSER_CODE, DiagnoserSettings
from ssme_detect.ssme.engine_residuals import LINKED_CODE
from ssme_detect.ssme.identification import IdentificationSettings

REMAKE = "run `.venv/bin/python scripts/make_shipped_models.py` (about 4 min) and commit it"


def _keys() -> dict[str, str]:
    import dataclasses

    ident = IdentificationSettings().to_dict()
    diag = {"diagnoser": dataclasses.asdict(DiagnoserSettings()), "ident": ident}
    return {
        "linked": cache_key("linked", ident, code=LINKED_CODE),
        "diagnoser": cache_key("diagnoser", diag, code=DIAGNOSER_CODE),
    }


def test_the_shipped_models_are_current() -> None:
    have = sorted(p.name for p in SHIPPED.glob("*.sdm"))
    want = sorted(f"{k}.sdm" for k in _keys().values())
    assert have == want, f"shipped {have}, the current code keys {want}: {REMAKE}"


@pytest.mark.slow  # it identifies the model (the session's `ssme-detect identify` run)
def test_the_shipped_linked_model_is_what_identification_gives_here(identify_run) -> None:  # type: ignore[no-untyped-def]
    # the key says the code is the same; this says the machine agrees to rounding
    shipped = LinkedModel.load(SHIPPED / f"{_keys()['linked']}.sdm")
    fresh = LinkedModel.load(identify_run[1] / "model.sdm")
    assert shipped.structure.indices == fresh.structure.indices
    np.testing.assert_allclose(shipped.coef, fresh.coef, rtol=1e-6, atol=1e-9 * np.abs(
        fresh.coef).max())  # fmt: skip


def test_the_fingerprint_follows_the_code_a_model_depends_on() -> None:
    ident = set(module_closure(LINKED_CODE))
    assert {"ssme_detect.engine.dynamics", "ssme_detect.ident.fit", "ssme_detect.ident.linked",
            "ssme_detect.engine.thermo"} <= ident  # fmt: skip
    # the command line, the gap tool and the benchmark are not behind the linked model
    assert not any(m.startswith(("ssme_detect.cli", "ssme_detect.gap", "ssme_detect.bench"))
                   for m in ident)  # fmt: skip
    diag = set(module_closure(DIAGNOSER_CODE))
    assert ident <= diag
    assert "ssme_detect.ssme.diagnoser" in diag
    assert code_fingerprint(LINKED_CODE) != code_fingerprint(DIAGNOSER_CODE)
