"""Fault signatures propagated through an identified model, and the GLR that uses them."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.detect import GLR, fault_signature
from ssme_detect.ident.alpha import AlphaStructure, random_alpha_model
from ssme_detect.residuals.generators import StateSpaceModel


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return random_alpha_model(AlphaStructure((2, 1, 1), 2), 4, spectral_radius=0.8)


def test_model_residual_signature_is_the_step_response(model) -> None:  # type: ignore[no-untyped-def]
    g = fault_signature(model, window=30, kind="input", residual="model")
    a, b, c = model.a, model.b, model.c
    expect = np.zeros_like(g)
    acc = np.zeros((a.shape[0], b.shape[1]))
    for i in range(1, 30):  # G(i) = sum_{j<i} C A^j B, and G(0) = 0 (one sample late)
        acc = a @ acc + b
        expect[i] = c @ acc
    np.testing.assert_allclose(g, expect, atol=1e-12)


def test_filter_residual_signature_settles_after_mu_samples(model) -> None:  # type: ignore[no-untyped-def]
    mu = model.structure.mu
    g = fault_signature(model, window=20, kind="input", residual="filter")
    a0, b, c = model.a0, model.b, model.c
    settled = c @ sum(np.linalg.matrix_power(a0, j) for j in range(mu)) @ b
    for i in range(mu, 20):  # e(n+1) = A0 e(n) + B nu, A0 nilpotent of index mu
        np.testing.assert_allclose(g[i], settled, atol=1e-12)
    # a sensor step is seen whole by the model residual; the filter tracks part of it and
    # settles after mu samples to (I - C sum_{j<mu} A0^j L) D
    np.testing.assert_allclose(
        fault_signature(model, window=5, kind="output", residual="model"),
        np.broadcast_to(np.eye(3), (5, 3, 3)),
    )
    fs = fault_signature(model, window=20, kind="output", residual="filter")
    np.testing.assert_allclose(fs[0], np.eye(3))
    part = c @ sum(np.linalg.matrix_power(a0, j) for j in range(mu)) @ model.l
    np.testing.assert_allclose(
        fs[mu:], np.broadcast_to(np.eye(3) - part, (20 - mu, 3, 3)), atol=1e-12
    )


def test_glr_with_a_propagated_signature_estimates_the_actuator_fault(model) -> None:  # type: ignore[no-untyped-def]
    # an actuator offset nu on input 0, seen on the model residual (white measurement
    # noise): the signature-matched GLR locates the onset and its Cramér-Rao interval
    # covers nu at the nominal rate
    rng = np.random.default_rng(5)
    reps, length, onset, nu, sigma, window = 600, 160, 60, 0.3, 1.0, 40
    direction = np.array([[1.0], [0.0]])
    g = fault_signature(model, window=window, kind="input", residual="model", directions=direction)
    u_cmd = np.zeros((reps, length, 2))
    u_act = u_cmd.copy()
    u_act[:, onset:, 0] += nu
    y_true = StateSpaceModel(model).run(u_act, np.zeros((reps, length, 3))).prediction
    y = y_true + sigma * rng.normal(size=y_true.shape)
    res = StateSpaceModel(model).run(u_cmd, y).residual
    det = GLR(sigma**2 * np.eye(3), 20.0, window=window, signature=g, restart=False)
    first = det.run(res).first_alarm
    delay = 15
    ok = (first >= onset) & (first + delay < length)
    assert ok.mean() > 0.95
    hits, onset_err = [], []
    for i in np.nonzero(ok)[0]:
        est = det.estimate(res[i], int(first[i]) + delay, guard=3)
        lo, hi = est.interval(0.95)
        hits.append(lo[0] <= nu <= hi[0])
        onset_err.append(est.onset - onset)
    m = len(hits)
    se = np.sqrt(0.95 * 0.05 / m)  # binomial se of a coverage near 95%
    assert abs(np.mean(hits) - 0.95) <= 3 * se
    err = np.abs(np.asarray(onset_err))
    # the onset is found within the first mu + 1 = 3 samples, where the signature still
    # rises (the median |error| is 2 on seeds 5-8, the estimates skewed late); past them
    # the signature is nearly a step, so the spread is wide (reported, not asserted)
    assert np.median(err) <= model.structure.mu + 1
    signed = np.asarray(onset_err)
    print(f"onset error: median {np.median(signed):+.0f}, |90th pct| {np.percentile(err, 90):.0f}")


def test_bad_input(model) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError, match="kind must be"):
        fault_signature(model, window=5, kind="valve")
    with pytest.raises(ConfigError, match="directions must be"):
        fault_signature(model, window=5, directions=np.ones((3, 1)))
    with pytest.raises(ConfigError, match="window must be"):
        fault_signature(model, window=0)
    with pytest.raises(ConfigError, match="not detectable"):
        GLR(np.eye(3), 10.0, window=3, signature=np.zeros((3, 3, 1)))
