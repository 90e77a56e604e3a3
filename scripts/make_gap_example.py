"""Write a real-looking example for ``ssme-detect gap`` (docs/gap.md's tutorial).

The "real" runs are engine runs on random throttle profiles whose chamber-pressure
transducer has a second-order lag (two 0.1 s poles: not the first-order candidate of the
library), with the default sensor noise, Pc logged in kPa under the name ``PC_KPA``, a
0.3 s dropout of the HPFTP speed, and 100 Hz logging; the simulated runs are the same
commands through the engine model, noise-free, logged at 25 Hz on a clock 0.12 s ahead.

    python scripts/make_gap_example.py gap-example
    ssme-detect gap --real gap-example/real --sim gap-example/sim \\
        --rename PC_KPA=pc_psia --units pc_psia=kPa:psia --json gap.json --report gap-report
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ssme_detect.engine import simulate
from ssme_detect.engine.sensors import DEFAULT_NOISE
from ssme_detect.ssme.scenarios import random_profile

INPUTS = ["opov_cmd_deg", "fpov_cmd_deg"]
OUTPUTS = ["pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm"]


def second_order_lag(x: np.ndarray, tau: float, dt: float) -> np.ndarray:
    """Two cascaded first-order lags of time constant ``tau``."""
    a = 1.0 - math.exp(-dt / tau)
    out = x.astype(float).copy()
    for _ in range(2):
        y = np.empty_like(out)
        y[0] = out[0]
        for k in range(1, out.size):
            y[k] = y[k - 1] + a * (out[k] - y[k - 1])
        out = y
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    real_dir, sim_dir = args.out / "real", args.out / "sim"
    real_dir.mkdir(parents=True, exist_ok=True)
    sim_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    for i in range(args.runs):
        prof = random_profile(rng, 10.0, n_segments=4, power=(90.0, 109.0))
        fine = simulate(prof, noise="none", duration=10.0, dt=0.02)  # the engine at 50 Hz
        t = fine.t_s
        df = fine.to_frame()[["t_s", *INPUTS, *OUTPUTS]]
        sim = df.iloc[::2].copy()  # the simulator logs at 25 Hz ...
        sim["t_s"] = sim["t_s"] - 0.12  # ... on a clock 0.12 s ahead
        sim = sim[sim["t_s"] >= 0.0]
        sim.to_csv(sim_dir / f"run{i}.csv", index=False)
        real = df.copy()
        real["pc_psia"] = second_order_lag(real["pc_psia"].to_numpy(), 0.1, 0.02)
        for c in OUTPUTS:
            real[c] = real[c] + DEFAULT_NOISE[c] * rng.standard_normal(len(real))
        # 100 Hz logging: interpolate the 50 Hz record
        t100 = np.arange(0.0, t[-1] + 1e-9, 0.01)
        real = real.set_index("t_s").reindex(np.union1d(t, t100)).interpolate().loc[t100]
        real.index.name = "t_s"
        real = real.reset_index()
        real.loc[(real["t_s"] > 4.0) & (real["t_s"] < 4.3), "s_hpft_rpm"] = np.nan
        real["PC_KPA"] = real.pop("pc_psia") * 6.894757
        real.to_csv(real_dir / f"run{i}.csv", index=False, float_format="%.6f")
    print(f"wrote {args.runs} real and simulated runs under {args.out}")


if __name__ == "__main__":
    main()
