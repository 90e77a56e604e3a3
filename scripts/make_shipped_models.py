"""Make the models shipped with the package: the default linked model and diagnoser.

``make demo`` and the commands that use the default models (``reproduce``, ``diagnose``,
``benchmark``, ``gap --model engine``) read them from ``src/ssme_detect/shipped/`` instead
of identifying and training them on first use (about four minutes on two cores). They are
keyed like cache entries (:func:`ssme_detect.core.cache.cache_key`): by their settings and by a
fingerprint of the code that makes them, so they are used only while that code is
unchanged. ``tests/ssme/test_shipped.py`` fails when they are stale; then run

    .venv/bin/python scripts/make_shipped_models.py

and commit the folder. The script makes them through the same functions a user's first
call runs (:func:`ssme_detect.ssme.engine_residuals.default_linked_model`,
:func:`ssme_detect.ssme.diagnoser_training.default_diagnoser`) with an empty cache, and
replaces every earlier shipped file.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    """Make both models; return 0."""
    with tempfile.TemporaryDirectory(prefix="ssme-detect-ship-") as tmp:
        os.environ["SSME_DETECT_CACHE"] = tmp
        from ssme_detect.core.cache import SHIPPED
        from ssme_detect.ssme.diagnoser_training import default_diagnoser
        from ssme_detect.ssme.engine_residuals import default_linked_model

        for old in SHIPPED.glob("*.sdm"):
            old.unlink()
        t0 = time.perf_counter()

        def say(m: str) -> None:
            print(f"[{time.perf_counter() - t0:6.1f} s] {m}", flush=True)

        default_linked_model(progress=say)
        default_diagnoser(progress=say)
        made = sorted(Path(tmp).glob("*.sdm"))
        SHIPPED.mkdir(exist_ok=True)
        for f in made:
            shutil.copyfile(f, SHIPPED / f.name)
            print(f"{SHIPPED / f.name}: {f.stat().st_size:,} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
