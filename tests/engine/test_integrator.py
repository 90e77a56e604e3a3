"""The fixed-step Rosenbrock integrator against scipy's Radau at rtol = 1e-9.

Issue #2: at the step settings the benchmark uses, the integrator agrees with
``solve_ivp(method="Radau", rtol=1e-9)`` on the paper profile within 0.1% on every output.
"""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.engine import (
    CommandHistory,
    EngineModel,
    IntegratorSettings,
    Scenario,
    nominal_commands,
    paper_profile,
    parse_faults,
    simulate,
    simulate_batch,
    steady_state,
)
from ssme_detect.engine import layout as L
from ssme_detect.engine.reference import integrate_reference

DT_TICK = 0.02
N_TICKS = 400  # 8 s


def _commands(model: EngineModel) -> CommandHistory:
    """The paper profile's nominal 50 Hz commands, fixed once (default integrator)."""
    cmds = nominal_commands(model, paper_profile(), DT_TICK, N_TICKS)
    return CommandHistory(np.arange(N_TICKS) * DT_TICK, cmds[:, 0], cmds[:, 1], name="paper")


def _reference(model: EngineModel, faults: tuple = ()) -> np.ndarray:
    hist = _commands(model)
    cmds = hist.on_grid(DT_TICK, N_TICKS)
    x0 = steady_state(model, float(cmds[0, 0]), float(cmds[0, 1]))
    _, outs = integrate_reference(model, x0, cmds, DT_TICK, 2, parse_faults(faults))
    return outs


def _run(model: EngineModel, faults: tuple = (), **settings: float):  # type: ignore[no-untyped-def]
    integ = IntegratorSettings(**settings)  # type: ignore[arg-type]
    return simulate(
        _commands(model), list(faults), duration=8.0, noise="none", model=model, integrator=integ
    )


def _max_rel_err(run, outs: np.ndarray) -> dict[str, float]:  # type: ignore[no-untyped-def]
    err = {}
    for i, name in enumerate(L.AUX_NAMES):
        ref = outs[:, i]
        scale = np.max(np.abs(ref))
        if scale == 0.0:  # leak flow of a run without leaks
            continue
        err[name] = float(np.max(np.abs(run.true(name) - ref)) / scale)
    return err


@pytest.mark.parametrize("faults", [(), ("opov-stuck:47.5",), ("fpov-stuck:55@2.0",)])
def test_agrees_with_radau_within_0_1_percent(model: EngineModel, faults: tuple) -> None:
    outs = _reference(model, faults)
    run = _run(model, faults)
    err = _max_rel_err(run, outs)
    worst = max(err, key=err.__getitem__)
    # error relative to each output's largest magnitude over the run
    assert err[worst] < 1e-3, (worst, err[worst])


def test_second_order_convergence(model: EngineModel) -> None:
    outs = _reference(model)
    errs = []
    for h in (0.01, 0.005):
        run = _run(model, max_step_s=h, jac_every=1)
        errs.append(_max_rel_err(run, outs)["pc_psia"])
    # ROS2 is second order: halving the step divides the error by about 4; at least 3
    # allows for the kinks of the rate limits and the CCV schedule (a first-order method
    # would give 2)
    assert errs[0] / errs[1] > 3.0


def test_jacobian_reuse_keeps_accuracy(model: EngineModel) -> None:
    # a W-method keeps its order with a stale Jacobian: reuse over 4 steps changes little
    a = _run(model, jac_every=1)
    b = _run(model, jac_every=4)
    rel = np.abs(a.true("pc_psia") - b.true("pc_psia")) / a.true("pc_psia")
    assert rel.max() < 1e-4


def test_batch_equals_single_runs(model: EngineModel) -> None:
    specs = ["opov-stuck:46", "fpov-stuck:58@1.5", "hpft-efficiency:0.03@2", ""]
    scen = [Scenario("paper", parse_faults([s] if s else []), seed=i) for i, s in enumerate(specs)]
    batch = simulate_batch(scen, model=model)
    for i, s in enumerate(specs):
        single = simulate("paper", [s] if s else [], seed=i, model=model)
        np.testing.assert_array_equal(batch[i].values, single.values)
