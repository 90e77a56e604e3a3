"""The closed loop's behaviours quoted in docs/engine.md, next to 0.3's loop.

``python scripts/controller_figures.py`` prints, for the default controller and for
``ControllerSettings.legacy()`` (0.3's): the true-Pc shift a 30 psia Pc sensor bias
causes at a steady 104.5 %; the largest OPOV command and the Pc and HPFT-speed overshoot
after the paper profile's 109 -> 90 % throttle-down with the OPOV stuck at 45 deg from
1 s (closed loop); and the CCV's largest closing against the nominal run in a replay of
the same fault; and the largest change of the nominal flight's valve commands (what every
replay replays) between the two controllers. Noise-free runs, so every figure is exact for
the code at hand.
"""

from __future__ import annotations

import numpy as np

from ssme_detect.engine import ControllerSettings, EngineModel, simulate


def figures(ctl: ControllerSettings, model: EngineModel) -> dict[str, float]:
    """The quoted figures for one controller."""
    kw = {"noise": "none", "model": model, "controller": ctl}
    st = {"power": 104.5, "mr": 6.03, "duration": 6.0, "mode": "closed"}
    nom = simulate("steady", **st, **kw)  # type: ignore[arg-type]
    bias = simulate("steady", ["sensor-bias:pc_psia:30@1"], **st, **kw)  # type: ignore[arg-type]
    late = nom.t_s >= 4.0
    shift = float(np.mean(bias.true("pc_psia")[late] - nom.true("pc_psia")[late]))
    cn = simulate("paper", mode="closed", **kw)  # type: ignore[arg-type]
    cf = simulate("paper", ["opov-stuck:45@1"], mode="closed", **kw)  # type: ignore[arg-type]
    after = cn.t_s >= 5.0
    rn = simulate("paper", **kw)  # type: ignore[arg-type]
    rf = simulate("paper", ["opov-stuck:45"], **kw)  # type: ignore[arg-type]
    return {
        "pc_shift_psia": shift,
        "opov_cmd_max_deg": float(cf["opov_cmd_deg"].max()),
        "pc_overshoot_psia": float(np.max(cf.true("pc_psia")[after] - cn.true("pc_psia")[after])),
        "hpft_overshoot_rpm": float(
            np.max(cf.true("s_hpft_rpm")[after] - cn.true("s_hpft_rpm")[after])
        ),
        "ccv_closing": float(np.max(rn.true("ccv_pos_frac") - rf.true("ccv_pos_frac"))),
    }


def main() -> int:
    """Print the table; return 0."""
    model = EngineModel()
    rows = {"default": figures(ControllerSettings(), model)}
    rows["0.3 (legacy)"] = figures(ControllerSettings.legacy(), model)
    keys = list(rows["default"])
    print("| controller | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    for name, r in rows.items():
        print(f"| {name} | " + " | ".join(f"{r[k]:.4g}" for k in keys) + " |")
    # what a replay's commands owe to the controller: its nominal flight, both ways
    gap = 0.0
    for profile in ("paper", "flight"):
        runs = [
            simulate(profile, noise="none", model=model, controller=c)
            for c in (ControllerSettings(), ControllerSettings.legacy())
        ]
        for col in ("opov_cmd_deg", "fpov_cmd_deg"):
            gap = max(gap, float(np.max(np.abs(runs[0][col] - runs[1][col]))))
    print(f"\nlargest change of the nominal flight's valve commands (paper, flight): {gap:.2g} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
