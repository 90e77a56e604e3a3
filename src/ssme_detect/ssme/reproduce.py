r"""The paper's whole pipeline: engine, linked model, residuals, training and the two tests.

Duyar & Merrill's "Fault Detection and Diagnosis" section, end to end:

1. the six training faults (OPOV stuck at 45, 47, 50 deg; FPOV stuck at 53, 57, 59.5 deg)
   are simulated on the ``paper`` profile (open-loop replay, noise-free, 8 s at 0.04 s);
2. their residuals of eq. (12), :math:`\delta y_2 = y - C_m x_m` (nonlinear simulation
   minus linked model, driven by the valve commands), in Pc and MR are the 200-sample
   inputs of the networks;
3. the two-level classifier (Fig. 5) is trained on them as in the paper: one-hot targets,
   the classifier level on all six windows, each severity network on the three of its
   valve (``"paper"``);
4. the two test faults, OPOV stuck at 47.5 deg and FPOV stuck at 55 deg, are simulated
   with the default sensor noise and classified (Figs. 6 and 7).

Trained on its three severities alone, a severity network reads an intermediate
severity through whatever the residual does between them, which is not linear in the
angle (the bind time and the plateau of the residual move unevenly). Beside the paper's
networks the pipeline therefore trains an ``"interpolated"`` severity level (beyond the
paper): the same anchors, plus intermediate severities drawn at random in the training
range, with barycentric targets (:mod:`~ssme_detect.classify.levels`), and noisy
windows. Both readings are reported.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.classify import TwoLevelClassifier
from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.fileio import ensure_folder
from ssme_detect.engine import parse_faults
from ssme_detect.engine.channels import SAMPLE_INTERVAL_S
from ssme_detect.engine.simulate import Scenario, simulate_batch
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.ssme.classifier import PAPER_CHANNELS, paper_classifier, paper_windows
from ssme_detect.ssme.engine_residuals import default_linked_model, engine_residuals

__all__ = [
    "PaperSettings",
    "fault_windows",
    "interpolated_faults",
    "interpolated_training_set",
    "reproduce",
    "stuck_test_faults",
]

TRAINING = (
    ("opov", 45.0),
    ("opov", 47.0),
    ("opov", 50.0),
    ("fpov", 53.0),
    ("fpov", 57.0),
    ("fpov", 59.5),
)
TESTS = (("opov", 47.5), ("fpov", 55.0))


def interpolated_faults(rng: np.random.Generator, n_interpolated: int) -> list[tuple[str, float]]:
    """The paper's six training faults plus ``n_interpolated`` stuck angles per valve
    drawn uniformly between that valve's training extremes."""
    faults = list(TRAINING)
    for valve in ("opov", "fpov"):
        anchors = [sev for v, sev in TRAINING if v == valve]
        faults += [
            (valve, float(x)) for x in rng.uniform(min(anchors), max(anchors), n_interpolated)
        ]
    return faults


def stuck_test_faults(n: int, rng: np.random.Generator) -> list[tuple[str, float]]:
    """``n`` test faults: the valve alternating (OPOV first), the stuck angle uniform in
    that valve's training range."""
    out = []
    for i in range(n):
        valve = ("opov", "fpov")[i % 2]
        sev = [s for v, s in TRAINING if v == valve]
        out.append((valve, float(rng.uniform(min(sev), max(sev)))))
    return out


@dataclass(frozen=True)
class PaperSettings:
    """Settings of :func:`reproduce` (the defaults are the paper's).

    Attributes
    ----------
    seed
        Seed of the networks and of the sensor noise.
    test_noise
        Sensor noise of the test runs: "default" or "none".
    n_interpolated
        Intermediate training severities per valve of the interpolated severity level.
    tests
        The test faults ``(valve, stuck angle [deg])``; the paper's two by default. The
        training faults are the paper's six (:data:`TRAINING`).
    """

    seed: int = 0
    test_noise: str = "default"
    n_interpolated: int = 12
    tests: tuple[tuple[str, float], ...] = TESTS

    def __post_init__(self) -> None:
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ConfigError(f"seed must be an integer >= 0; got {describe(self.seed)}")
        if self.test_noise not in ("default", "none"):
            raise ConfigError(
                f"test_noise must be 'default' or 'none'; got {describe(self.test_noise)}"
            )
        if not isinstance(self.n_interpolated, int) or self.n_interpolated < 1:
            raise ConfigError(
                f"n_interpolated must be an integer >= 1; got {describe(self.n_interpolated)}"
            )
        for i, test in enumerate(self.tests):
            ok = (
                isinstance(test, tuple)
                and len(test) == 2
                and test[0] in ("opov", "fpov")
                and isinstance(test[1], int | float)
            )
            if not ok:
                raise ConfigError(
                    f"tests[{i}] must be a (valve, severity_deg) pair with valve 'opov' or "
                    f"'fpov'; got {describe(test)}"
                )


def _spec(valve: str, severity: float) -> str:
    return f"{valve}-stuck:{severity:g}"


def fault_windows(
    linked: LinkedModel,
    faults: Sequence[tuple[str, float]],
    *,
    noise: str = "none",
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Pc and MR residual windows ``(n, 200)`` of eq. (12) for stuck-valve faults.

    Each fault ``(valve, severity)`` is simulated on the paper profile (run ``i`` with
    sensor-noise seed ``seed + i``).
    """
    scen = [
        Scenario("paper", faults=parse_faults(_spec(v, s)), seed=seed + i)
        for i, (v, s) in enumerate(faults)
    ]
    res = engine_residuals(simulate_batch(scen, noise=noise), linked)
    return res.dy2[:, :, res.channel("pc_psia")], res.dy2[:, :, res.channel("mr")]


def _train_paper(
    linked: LinkedModel, seed: int
) -> tuple[TwoLevelClassifier, np.ndarray, np.ndarray]:
    pc, mr = fault_windows(linked, TRAINING)
    clf = paper_classifier(seed=seed).fit(
        paper_windows(pc, mr), [v for v, _ in TRAINING], [s for _, s in TRAINING]
    )
    return clf, pc, mr


def interpolated_training_set(
    linked: LinkedModel, s: PaperSettings
) -> tuple[list[tuple[str, float]], np.ndarray, np.ndarray]:
    """The interpolated level's training faults and their noisy Pc and MR windows.

    The paper's six faults plus ``s.n_interpolated`` severities per valve drawn
    uniformly between its training extremes (seed ``s.seed``), with the default sensor
    noise (seeds from ``10_000 + s.seed``).
    """
    faults = interpolated_faults(np.random.default_rng(s.seed), s.n_interpolated)
    pc, mr = fault_windows(linked, faults, noise="default", seed=10_000 + s.seed)
    return faults, pc, mr


def _train_interpolated(linked: LinkedModel, s: PaperSettings) -> TwoLevelClassifier:
    faults, pc, mr = interpolated_training_set(linked, s)
    return paper_classifier(seed=s.seed, severity_targets="interpolated").fit(
        paper_windows(pc, mr), [v for v, _ in faults], [sev for _, sev in faults]
    )


def reproduce(
    out: str | Path,
    settings: PaperSettings | None = None,
    *,
    linked: LinkedModel | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the paper's pipeline; write Figs. 4, 6, 7 into ``out``; return the results.

    Returns
    -------
    dict
        ``{"tests": [{"fault", "predicted", "classifier": {"pc": [a_opov, a_fpov], "mr":
        [...]}, "severity_deg": {"pc", "mr"}, "severity_deg_paper_training": {"pc",
        "mr"}, ...}], "figures": [...]}``; activations in the order [OPOV, FPOV].
    """
    from ssme_detect.plots import plot_network_responses, plot_paper_residuals

    s = settings if settings is not None else PaperSettings()
    say = progress or (lambda _m: None)
    out_dir = Path(out)
    ensure_folder(out_dir)
    if linked is None:
        say("linked model (shipped, cached, or identified once: ~30 s)")
        linked = default_linked_model(progress=say)
    say("training the paper's six networks on the six scenarios")
    paper, pc_train, mr_train = _train_paper(linked, s.seed)
    say("training the interpolated severity level")
    interp = _train_interpolated(linked, s)
    say("the two tests")
    pc_test, mr_test = fault_windows(linked, s.tests, noise=s.test_noise, seed=1000 + s.seed)
    tests: list[dict[str, Any]] = []
    for i, (valve, sev) in enumerate(s.tests):
        window = paper_windows(pc_test[i], mr_test[i])
        c = paper.classify(window)
        sp = paper.severity(window, valve)
        si = interp.severity(window, valve)
        tests.append(
            {
                "fault": _spec(valve, sev),
                "predicted": c.predicted,
                "classifier": {k: [float(a) for a in c.activations[k]] for k in PAPER_CHANNELS},
                "severity_deg": {k: si.estimates[k] for k in PAPER_CHANNELS},
                "severity_deg_paper_training": {k: sp.estimates[k] for k in PAPER_CHANNELS},
                "severity_activations_paper_training": {
                    k: [float(a) for a in sp.activations[k]] for k in PAPER_CHANNELS
                },
                "extrapolation": si.extrapolation,
            }
        )
    t = np.arange(pc_train.shape[1]) * SAMPLE_INTERVAL_S
    figs = [
        str(plot_paper_residuals(t, pc_train, mr_train, TRAINING, out_dir / "fig4_residuals.png"))
    ]
    for i, entry in enumerate(tests):  # the paper's Figs. 6 and 7, then 8, 9, ...
        valve, sev = s.tests[i]
        figs.append(
            str(
                plot_network_responses(
                    entry["fault"],
                    entry["classifier"],
                    entry["severity_activations_paper_training"],
                    entry["severity_deg_paper_training"],
                    paper.severities_[valve],
                    out_dir / f"fig{6 + i}_{valve}_{sev:g}.png",
                )
            )
        )
    return {"tests": tests, "figures": figs}
