"""Engine simulation speed: the batched Rosenbrock kernel against scipy's Radau.

Measured in one run, on the same model and the same 8 s command history (the paper
profile's nominal 50 Hz commands, replayed open loop):

* one-off costs: a cold start in a fresh process with an empty numba cache (import,
  compile, trim map, one run), and the first call in this process (cache load);
* engine-seconds simulated per wall-second, for one run and for a batch of 256 runs;
* ``solve_ivp(method="Radau")`` at rtol 1e-9 (the accuracy reference) and at rtol 1e-6,
  and the kernel's speed-up over each;
* the kernel's largest error against the rtol 1e-9 reference, over every output.

Usage: ``python benchmarks/engine_speed.py [--json FILE] [--batch 256] [--repeat 3]``.
Target (issue #2): the batch of 256 in under 2 s on a 2-core machine, compile excluded,
i.e. ``batch_engine_s_per_s >= 1000``.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

from ssme_detect.core.fileio import provenance, write_json
from ssme_detect.engine import (
    CommandHistory,
    EngineModel,
    IntegratorSettings,
    Scenario,
    nominal_commands,
    paper_profile,
    simulate,
    simulate_batch,
    steady_state,
)
from ssme_detect.engine import layout as L
from ssme_detect.engine.reference import integrate_reference

DURATION = 8.0
DT_TICK = 0.02


def _best(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _cold_start_s() -> float:
    """Wall time of a fresh process that compiles every kernel (empty numba cache)."""
    code = "from ssme_detect.engine import simulate; simulate('paper', noise='none')"
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, env=env)
        return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", default=None, help="write the results here")
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    t0 = time.perf_counter()
    model = EngineModel()
    n_ticks = round(DURATION / DT_TICK)
    cmds = nominal_commands(model, paper_profile(), DT_TICK, n_ticks)
    hist = CommandHistory(np.arange(n_ticks) * DT_TICK, cmds[:, 0], cmds[:, 1], name="paper")
    integ = IntegratorSettings()
    first = simulate(hist, duration=DURATION, noise="none", model=model, integrator=integ)
    compile_s = time.perf_counter() - t0

    single_s = _best(
        lambda: simulate(hist, duration=DURATION, noise="none", model=model, integrator=integ),
        args.repeat,
    )
    scen = [Scenario(hist, (), seed=i) for i in range(args.batch)]
    batch_s = _best(
        lambda: simulate_batch(
            scen, duration=DURATION, noise="none", model=model, integrator=integ
        ),
        args.repeat,
    )

    x0 = steady_state(model, float(cmds[0, 0]), float(cmds[0, 1]))
    t0 = time.perf_counter()
    _, ref = integrate_reference(model, x0, cmds, DT_TICK, 2, rtol=1e-9)
    radau9_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    integrate_reference(model, x0, cmds, DT_TICK, 2, rtol=1e-6)
    radau6_s = time.perf_counter() - t0

    err = {}
    for i, name in enumerate(L.AUX_NAMES):
        scale = np.max(np.abs(ref[:, i]))
        if scale > 0:
            err[name] = float(np.max(np.abs(first.true(name) - ref[:, i])) / scale)
    worst = max(err, key=err.__getitem__)

    cold_s = _cold_start_s()
    result = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
        "settings": {
            "max_step_s": integ.max_step_s,
            "jac_every": integ.jac_every,
            "duration_s": DURATION,
            "batch": args.batch,
        },
        "cold_start_s": cold_s,
        "first_call_s": compile_s,
        "single_wall_s": single_s,
        "single_engine_s_per_s": DURATION / single_s,
        "batch_wall_s": batch_s,
        "batch_engine_s_per_s": args.batch * DURATION / batch_s,
        "radau_rtol1e-9_wall_s": radau9_s,
        "radau_rtol1e-6_wall_s": radau6_s,
        "speedup_single_vs_radau_1e-9": radau9_s / single_s,
        "speedup_single_vs_radau_1e-6": radau6_s / single_s,
        "speedup_batch_per_run_vs_radau_1e-6": radau6_s / (batch_s / args.batch),
        "max_rel_error_vs_radau": err[worst],
        "worst_output": worst,
    }
    for k, v in result.items():
        print(f"{k:38s} {v}")
    if args.json:
        write_json(
            args.json,
            {
                **result,
                "provenance": provenance({"benchmark": "engine_speed", **result["settings"]}),
            },
        )


if __name__ == "__main__":
    main()
