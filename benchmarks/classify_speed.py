"""Training time of the paper's six networks, against scikit-learn's MLPClassifier.

Trains :class:`~ssme_detect.classify.TwoLevelClassifier` (two 200-20-2 and four 200-20-3
networks) on the six paper scenarios' eq. (12) residual windows, and, on the same
windows, scikit-learn's ``MLPClassifier`` with the same shape (200-20 sigmoid hidden
layer) for the classifier level of each residual, measured in one run.

Target (issue #5): training all six paper networks takes <= 5 s on CPU.

Usage: ``python benchmarks/classify_speed.py [--json FILE] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import time
import warnings

from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPClassifier

from ssme_detect.core.fileio import provenance, write_json
from ssme_detect.ssme.classifier import paper_classifier, paper_windows
from ssme_detect.ssme.engine_residuals import default_linked_model
from ssme_detect.ssme.reproduce import TRAINING, fault_windows


def _best(fn, repeats: int) -> float:  # type: ignore[no-untyped-def]
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    linked = default_linked_model()
    pc, mr = fault_windows(linked, TRAINING)
    valve = [v for v, _ in TRAINING]
    sev = [s for _, s in TRAINING]
    windows = paper_windows(pc, mr)
    paper_classifier(seed=0).fit(windows, valve, sev)  # warm-up: torch's first call
    t_ours = _best(lambda: paper_classifier(seed=0).fit(windows, valve, sev), args.repeats)

    def sklearn_fit() -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            for x in (pc, mr):
                MLPClassifier((20,), activation="logistic", max_iter=300, random_state=0).fit(
                    (x - x.mean(0)) / x.std(), valve
                )

    t_sk = _best(sklearn_fit, args.repeats)
    result = {
        "six_networks_s": t_ours,
        "sklearn_two_classifier_networks_s": t_sk,
        # > 1: one of our networks trains faster than one of scikit-learn's
        "speed_ratio_vs_sklearn_per_network": (t_sk / 2) / (t_ours / 6),
        "target_s": 5.0,
    }
    for k, v in result.items():
        print(f"{k:48s} {v:.3f}")
    if args.json:
        write_json(
            args.json,
            {**result, "provenance": provenance({"benchmark": "classify_speed", **vars(args)})},
        )


if __name__ == "__main__":
    main()
