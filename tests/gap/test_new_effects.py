"""The effects real plants have beyond the SSME's 14, each found when it is hidden.

Issue 18: a hardening spring (Silverbox), a static sensor map, a floor, a level-dependent
lag. Each hidden effect is made here by other code than its candidate
(:mod:`ssme_detect.gap.nonlinear`, :mod:`ssme_detect.gap.feedback`): a plain loop of the
true nonlinear recursion about the plant's own operating point, a sinh map, a softplus
floor, a lag whose time constant follows the lagged value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssme_detect.core.intake import RealRuns
from ssme_detect.gap import diagnose_gap
from ssme_detect.gap.feedback import FeedbackTerm, StateSpace, simulate_feedback
from ssme_detect.gap.report import gap_markdown
from ssme_detect.ident import AlphaModel, AlphaStructure
from ssme_detect.workflow.model import PlantModel

SIGMA = 0.01  # sensor noise of the "real" runs, in output units
N_RUNS, N = 6, 1500
KNEE = 0.2 * SIGMA  # of the soft floor


@pytest.fixture(scope="module")
def model() -> PlantModel:
    r"""A mass on a spring: poles at 4 Hz with 8 % damping, sampled at 100 Hz, unit DC gain.

    In alpha-canonical form with one output of index 2, :math:`A = A_0 + K C` is
    :math:`[[0, k_0], [1, k_1]]`, of characteristic polynomial
    :math:`\lambda^2 - k_1 \lambda - k_0`: poles :math:`r e^{\pm i\theta}` give
    :math:`k_1 = 2 r \cos\theta`, :math:`k_0 = -r^2`.
    """
    theta = 2 * np.pi * 4.0 * 0.01
    r = math.exp(-0.08 * 2 * np.pi * 4.0 * 0.01)
    k = np.array([[-(r**2)], [2 * r * math.cos(theta)]])
    st = AlphaStructure((2,), 1)
    b = np.array([[0.0], [1.0]])
    probe = AlphaModel(st, k, np.eye(1), b, dt=0.01)
    gain = float((probe.c @ np.linalg.solve(np.eye(2) - probe.a, probe.b))[0, 0])
    truth = AlphaModel(st, k, np.eye(1), b / gain, dt=0.01, y0=np.array([2.0]),
                       u0=np.array([0.0]))  # fmt: skip
    return PlantModel(truth, ("force",), ("x",), np.zeros(1), r, 0.0, "given")


def _inputs(n_runs: int = N_RUNS, n: int = N, seed: int = 3) -> np.ndarray:
    """Band-limited random forces (white noise through a 10 Hz Butterworth), larger from
    run to run."""
    from scipy.signal import butter, sosfilt

    rng = np.random.default_rng(seed)
    sos = butter(4, 10.0, fs=100.0, output="sos")
    w = sosfilt(sos, rng.standard_normal((n_runs, n + 200)), axis=1)[:, 200:]
    w /= w.std()
    return ((0.4 + 0.25 * np.arange(n_runs))[:, None] * w)[..., None]


def _real(model: PlantModel, y: np.ndarray, u: np.ndarray) -> RealRuns:
    y = y + SIGMA * np.random.default_rng(4).standard_normal(y.shape)
    names = tuple(f"run{i}" for i in range(y.shape[0]))
    return RealRuns(names, np.arange(y.shape[1]) * model.dt, u, y, model.input_names,
                    model.output_names)  # fmt: skip


def _diagnose(model: PlantModel, real: RealRuns, **kw):  # type: ignore[no-untyped-def]
    return diagnose_gap(real, simulator=model, noise_var={"x": SIGMA**2}, pairs=False, **kw)


def _stiff(model: PlantModel, u: np.ndarray, k3: float) -> np.ndarray:
    """The true hardening spring, written out: x+ = A x + B (u - u0 - k3 (y - y0)^3)."""
    a, b, c, u0, y0 = model.state_space()
    out = np.empty((u.shape[0], u.shape[1], 1))
    for i in range(u.shape[0]):
        x = np.linalg.solve(np.eye(a.shape[0]) - a, b @ (u[i, 0] - u0))
        for k in range(u.shape[1]):
            y = float((y0 + c @ x)[0])
            out[i, k, 0] = y
            x = a @ x + b @ (u[i, k] - u0 - k3 * (y - y0[0]) ** 3)
    return out


def test_feedback_without_a_force_is_the_plant_itself(model: PlantModel) -> None:
    u = _inputs(2, 400)
    ss = StateSpace(*model.state_space())
    np.testing.assert_allclose(simulate_feedback(ss, u, []), model.simulate(u), atol=1e-12)
    # a force clipped at L: beyond it the force no longer grows
    loose = simulate_feedback(ss, u, [FeedbackTerm(0, 0, 1e6, 0.0, 1e-3)])
    assert np.all(np.isfinite(loose))


def test_a_hardening_spring_is_named_stiffness_with_its_coefficient(model: PlantModel) -> None:
    u = _inputs()
    y_lin = model.simulate(u)
    sd = float(np.std(y_lin))
    k3 = 0.3 / sd**2 * float(np.std(u)) / sd  # a force of 0.3 input SD at 1 output SD
    res = _diagnose(model, _real(model, _stiff(model, u, k3), u))
    att = res.attribution
    assert (att.verdict, att.verdict_channel) == ("stiffness", "x->force")
    fit = att.ranking[0]
    assert fit.shrink_ratio >= 1.3
    # the candidate's centre is the simulated mean, the truth's the operating point: they
    # differ by the mean of y_lin - y0, small against the SD; within 10 %
    assert fit.params["cubic force"] == pytest.approx(k3, rel=0.1)
    assert res.where.localisation["dimension"] == "amplitude"


def test_stiffness_is_untested_without_a_state_space_form(model: PlantModel) -> None:
    u = _inputs(4, 600)
    real = _real(model, _stiff(model, u, 1.0), u)
    res = diagnose_gap(real, simulator=lambda uu: model.simulate(uu), pairs=False)
    assert "stiffness" in {x["effect"] for x in res.attribution.untested}


@pytest.mark.parametrize(
    ("name", "make"),
    [
        # a sensor whose span grows at the ends: m + s sinh(k z)/k, z = (y - m)/s
        ("output-nonlinearity", lambda y, m, s: m + s * np.sinh(1.2 * (y - m) / s) / 1.2),
        # a soft floor two SD below the mean (knee a fifth of the noise)
        ("saturation",
         lambda y, m, s: (m - 2 * s) + KNEE * np.logaddexp(0.0, (y - m + 2 * s) / KNEE)),
    ],
)  # fmt: skip
def test_a_hidden_static_output_effect_is_named(model: PlantModel, name: str, make) -> None:  # type: ignore[no-untyped-def]
    u = _inputs()
    y = model.simulate(u)
    m, s = float(np.mean(y)), float(np.std(y))
    res = _diagnose(model, _real(model, make(y, m, s), u))
    assert (res.attribution.verdict, res.attribution.verdict_channel) == (name, "x")
    best = res.attribution.ranking[0]
    if name == "saturation":  # its bottom shape, said as where it clips: the floor, within a few
        # knees (a hard clip's best fit to a softplus sits about ln 2 knees above it)
        low, high = best.clip_levels
        assert abs(low - (m - 2 * s)) < 5 * KNEE
        assert high == math.inf
    else:
        assert best.clip_levels is None


def test_a_lag_that_slows_with_the_level_is_named_level_lag(model: PlantModel) -> None:
    # steps between random levels: transients low in the range (fast) and high (slow),
    # which no constant lag matches
    rng = np.random.default_rng(11)
    levels = rng.uniform(-3.0, 3.0, size=(N_RUNS, N // 150 + 1))
    u = np.repeat(levels, 150, axis=1)[:, :N, None]
    y = model.simulate(u)
    lo, hi = float(y.min()), float(y.max())
    tau_top = 0.15  # s, at the highest level; made on a 10x finer grid, tau of the lagged value
    out = np.empty_like(y)
    for i in range(y.shape[0]):
        fine = np.repeat(y[i, :, 0], 10)
        z = fine[0]
        for k, v in enumerate(fine):
            tau = max(tau_top * (z - lo) / (hi - lo), 1e-9)
            z += (1.0 - math.exp(-0.001 / tau)) * (v - z)
            if k % 10 == 9:
                out[i, k // 10, 0] = z
    res = _diagnose(model, _real(model, out, u))
    assert (res.attribution.verdict, res.attribution.verdict_channel) == ("level-lag", "x")


def test_an_unexplained_gap_is_described_and_its_partial_corrections_listed(
    model: PlantModel,
) -> None:
    # a stiffness on a simulator that cannot feed back: no named effect explains it,
    # but the description finds its class and shrinks it on the held-out runs
    u = _inputs()
    y = _stiff(model, u, 3.0 / float(np.std(model.simulate(u))) ** 3 * float(np.std(u)))
    real = _real(model, y, u)
    res = diagnose_gap(real, simulator=lambda uu: model.simulate(uu), noise_var={"x": SIGMA**2},
                       pairs=False)  # fmt: skip
    doc = res.to_dict()
    assert doc["verdict"] == "unexplained"
    d = doc["description"]
    assert d["class"] in ("static", "dynamic-nonlinear")  # a stiffness is not linear
    assert d["class"] == min(d["classes"], key=lambda c: c["bic"])["class"]
    assert d["shrink_ratio"] >= 1.3
    assert d["heldout_nrmse_after"] < d["heldout_nrmse_before"]
    assert "amplitude" in d["dependence"]
    assert "not a physical cause" in d["label"]
    text = gap_markdown(doc)  # the report and the terminal say it too
    assert f"What is left, described ({d['label']}): **{d['class']}**" in text
    if doc["partial"]:
        assert "Partial corrections (significant, but they leave too much" in text
    for p in doc["partial"]:  # significant but not enough
        fit = next(
            f
            for f in res.attribution.ranking
            if (f.effect, f.channel) == (p["effect"], p["channel"])
        )
        assert fit.significant
        assert not fit.adequate
