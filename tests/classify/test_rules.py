"""Decision, probability and severity rules on hand-made activations."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.classify import (
    combine,
    decide,
    extrapolation,
    fault_probabilities,
    weighted_severity,
)
from ssme_detect.core.errors import ConfigError

FPOV = (53.0, 57.0, 59.5)
VALVES = ("opov", "fpov")


@pytest.mark.parametrize(
    ("a", "expected"),
    [
        ([0.9, 0.1], "opov"),
        ([0.1, 0.9], "fpov"),
        ([0.7, 0.55], "opov"),  # both reach 0.5: the larger wins
        ([0.5, 0.2], "opov"),  # 0.5 itself is enough
        ([0.45, 0.3], "none"),  # nothing reaches 0.5
        ([0.6, 0.6], "none"),  # a tie is no decision
    ],
)
def test_decision_rule(a: list[float], expected: str) -> None:
    assert decide(np.array([a]), VALVES)[0] == expected


def test_combined_evidence_is_the_mean_of_the_two_networks() -> None:
    pc, mr = np.array([[0.9, 0.2]]), np.array([[0.3, 0.1]])
    np.testing.assert_allclose(combine(pc, mr), [[0.6, 0.15]])
    assert decide(combine(pc, mr), VALVES)[0] == "opov"  # one confident network outvotes
    np.testing.assert_allclose(combine(pc, mr, np.array([[0.0, 0.9]])), [[0.4, 0.4]])


def test_probabilities_sum_to_one_and_their_argmax_is_the_decision() -> None:
    a = np.random.default_rng(5).uniform(size=(2000, 2))
    p = fault_probabilities(a, VALVES)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    assert np.array_equal(np.asarray([*VALVES, "none"])[p.argmax(axis=1)], decide(a, VALVES))
    # the formula for two classes, term by term
    ao, af = a[:, 0], a[:, 1]
    raw = np.stack([ao * (1 - af), af * (1 - ao), (1 - ao) * (1 - af)], axis=1)
    np.testing.assert_allclose(p, raw / raw.sum(axis=1, keepdims=True), rtol=1e-12)
    saturated = fault_probabilities(np.array([[1.0, 1.0], [0.0, 0.0]]), VALVES)
    assert np.isfinite(saturated).all()
    np.testing.assert_allclose(saturated[1], [0.0, 0.0, 1.0], atol=1e-11)


def test_weighted_severity_is_the_activation_weighted_mean() -> None:
    a = np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.0, 0.2, 0.2], [0.1, 0.6, 0.3]])
    expected = [53.0, 55.0, 58.25, (5.3 + 34.2 + 17.85) / 1.0]
    np.testing.assert_allclose(weighted_severity(a, FPOV), expected, rtol=1e-12)


def test_extrapolation_flags_weight_piled_on_an_edge_severity() -> None:
    a = np.array(
        [
            [0.95, 0.05, 0.0],  # all on 53 deg: the true severity may be below it
            [0.0, 0.04, 0.96],  # all on 59.5 deg
            [0.5, 0.5, 0.0],  # between 53 and 57: interpolation
            [0.05, 0.9, 0.05],  # on the middle severity
            [0.85, 0.15, 0.0],  # near the edge but not only there
        ]
    )
    np.testing.assert_array_equal(extrapolation(a), [True, True, False, False, False])
    np.testing.assert_array_equal(extrapolation(a, 0.8)[4], True)
    with pytest.raises(ConfigError, match=r"edge_weight must be in \[0.5, 1\]"):
        extrapolation(a, 0.3)


@pytest.mark.parametrize("k", [1, 3, 5])
def test_any_number_of_fault_classes(k: int) -> None:
    """The decision and the probabilities' arg-max agree for any K (see rules.py)."""
    names = tuple(f"f{i}" for i in range(k))
    a = np.random.default_rng(k).uniform(size=(4000, k))
    p = fault_probabilities(a, names)
    assert p.shape == (4000, k + 1)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    assert np.array_equal(np.asarray([*names, "none"])[p.argmax(axis=1)], decide(a, names))
    assert set(decide(a, names)) == {*names, "none"}  # every answer occurs in 4000 draws


def test_the_paper_default_is_deprecated_and_bad_names_are_refused() -> None:
    with pytest.warns(DeprecationWarning, match="pass faults="):
        assert decide(np.array([[0.9, 0.1]]))[0] == "opov"
    with pytest.raises(ConfigError, match="faults must name the 3 fault classes"):
        decide(np.zeros((1, 3)))
    with pytest.raises(ConfigError, match="faults must name the 2 columns"):
        fault_probabilities(np.zeros((1, 2)), ("a",))


def test_many_saturated_classes_do_not_underflow() -> None:
    """40 classes near 1: the products of (1 - a) underflow; the logs do not."""
    a = np.full((3, 40), 1.0 - 1e-9)
    a[1, 7] = 1.0  # clipped to 1 - 1e-12: the most likely
    p = fault_probabilities(a, tuple(f"f{i}" for i in range(40)))
    assert np.isfinite(p).all()
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    assert p[1].argmax() == 7


def test_the_paper_names_of_0_2_still_read_and_warn_at_the_caller() -> None:
    import ssme_detect.classify as classify
    from ssme_detect.classify import rules

    for module, name, value in [
        (classify, "VALVES", ("opov", "fpov")),
        (classify, "NETWORK_NAMES", ("pc", "mr", "pc-opov", "pc-fpov", "mr-opov", "mr-fpov")),
        (rules, "FAULT_CLASSES", ("opov", "fpov", "none")),
    ]:
        with pytest.warns(DeprecationWarning, match=f"{name} is deprecated") as record:
            got = getattr(module, name)
        assert got == value
        assert record[0].filename == __file__, name
    with pytest.raises(AttributeError):
        rules.NETWORK_NAMES  # noqa: B018  (never a name of rules)
