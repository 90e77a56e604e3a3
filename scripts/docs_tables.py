"""Generate the tables in docs/engine.md from the code, or check that they are current.

Every number in the engine docs comes from here: the parameter table (with sources),
the calibration against published figures, the time constants and the step responses.
``python scripts/docs_tables.py --write`` rewrites the blocks between
``<!-- BEGIN name -->`` and ``<!-- END name -->`` markers; ``--check`` (and the test
``tests/test_docs.py``) fails if any block differs from what the code gives now. The
identification results in docs/identification.md come from ``ssme-detect identify``
(``--write`` runs it; ``tests/ssme/test_identification.py`` checks them against its own run).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "engine.md"
IDENT_DOC = Path(__file__).resolve().parents[1] / "docs" / "identification.md"


def _fmt(v: float) -> str:
    return f"{v:,.4g}" if abs(v) < 1e4 else f"{v:,.0f}"


def parameters() -> str:
    from ssme_detect.engine import parameter_table

    rows = ["| parameter | value | unit | source |", "|---|---|---|---|"]
    for r in parameter_table():
        rows.append(f"| `{r['name']}` | {r['value']:g} | {r['unit']} | {r['source']} |")
    return "\n".join(rows)


def calibration() -> str:
    from ssme_detect.engine import EngineModel, trim

    model = EngineModel()
    o = trim(model, 104.5, 6.03).outputs
    pub = [
        ("chamber pressure Pc [psia]", "pc_psia", 2870.0, 0.05),
        ("HPFTP speed [rpm]", "s_hpft_rpm", 34360.0, 0.05),
        ("HPOTP speed [rpm]", "s_hpot_rpm", 22220.0, 0.05),
        ("FPB pressure [psia]", "p_fpb_psia", 4793.0, 0.05),
        ("OPB pressure [psia]", "p_opb_psia", 4812.0, 0.05),
        ("total flow [lb/s]", "flow_total_lbs", 1085.0, 0.05),
        ("FPB temperature [K]", "t_fpb_k", 983.0, 0.10),
        ("OPB temperature [K]", "t_opb_k", 739.0, 0.10),
        ("HPFT turbine power [hp]", "power_hpft_hp", 63080.0, 0.10),
        ("HPOT turbine power [hp]", "power_hpot_hp", 22880.0, 0.10),
    ]
    rows = ["| quantity | published | model | error | tolerance |", "|---|---|---|---|---|"]
    for label, key, value, tol in pub:
        m = o[key]
        err = round(100 * (m / value - 1), 1) + 0.0  # no "-0.0%"
        rows.append(f"| {label} | {_fmt(value)} | {_fmt(m)} | {err:+.1f}% | {100 * tol:.0f}% |")
    d = model.calibration.design
    pc_rpl = model.pc_rpl_pa / 6894.757293168
    rows.append("")
    rows.append(
        f"Chamber pressure at 100% RPL: {pc_rpl:,.0f} psia, so 109% is {1.09 * pc_rpl:,.0f} psia "
        "(published: 2,994-3,008)."
    )
    rows.append("")
    rows.append(
        f"Derived at the design point: fuel {d['fuel_flow_lbs']:.1f} lb/s, oxidizer "
        f"{d['ox_flow_lbs']:.1f} lb/s, LPOTP drive recirculation {d['recirculation_lbs']:.1f} "
        f"lb/s; FPB fuel {d['fpb_fuel_lbs']:.1f}, OPB fuel {d['opb_fuel_lbs']:.1f}, fuel "
        f"bypass to the chamber {d['mcc_fuel_bypass_lbs']:.1f} lb/s; turbine efficiency "
        f"{d['eta_hpft']:.3f} (both); hot-gas manifold {d['p_hgm_psia']:.0f} psia and "
        f"{d['t_hgm_k']:.0f} K; c* {d['cstar_m_s']:.0f} m/s; throat area (times c* "
        f"efficiency) {d['throat_area_m2']:.4f} m^2."
    )
    return "\n".join(rows)


def thermo() -> str:
    from ssme_detect.engine import load_thermo_table

    t = load_thermo_table()
    r = t.reactants
    mr_hi = t.mr0 + t.dmr * (t.n_mr - 1)
    p_hi = t.p0 + t.dp * (t.n_p - 1)
    lines = [
        f"Grid: MR {t.mr0:.2f}-{mr_hi:.2f} in steps of {t.dmr:g}, {t.p0 / 1e6:g}-{p_hi / 1e6:g} "
        f"MPa in steps of {t.dp / 1e6:g} MPa. Reactants: oxidizer at {r['ox_inlet_t_k']:.1f} K, "
        f"fuel at {r['fuel_inlet_t_k']:.1f} K (calibrated).",
        "",
        "| pump | inlet density [kg/m^3] | outlet density [kg/m^3] | "
        "isentropic rise [J/kg] | effective density [kg/m^3] |",
        "|---|---|---|---|---|",
    ]
    for name, p in t.propellants["pumps"].items():
        lines.append(
            f"| {name} | {p['rho_in']:.1f} | {p['rho_out']:.1f} | {p['dh_s_j_kg']:,.0f} | "
            f"{p['rho_eff']:.1f} |"
        )
    mcc = t.checks["mcc"]
    lines += [
        "",
        f"Main chamber at MR 6.03 and 2,870 psia: {mcc['t_k']:.0f} K, equilibrium c* "
        f"{mcc['cstar_m_s']:.0f} m/s (ideal-gas formula with frozen gamma: "
        f"{mcc['cstar_ideal_m_s']:.0f} m/s). Oxidizer preburner at MR 0.60 and 4,812 psia: "
        f"{t.checks['opb']['t_k']:.1f} K (published 739 K).",
    ]
    return "\n".join(lines)


def dynamics() -> str:
    from ssme_detect.engine import EngineModel, linearize, step_response

    model = EngineModel()
    lines = []
    for power, mr in ((104.5, 6.03), (70.0, 6.0)):
        tau = linearize(model, power, mr).time_constants()
        lines.append(
            f"At {power:g}% and MR {mr:g}, the time constants of the linearised model are "
            + ", ".join(f"{1000 * t:.1f}" for t in tau)
            + " ms."
        )
        lines.append("")
        lines.append(
            "| step of 0.5 deg | output | gain per deg | time to 63% [s] | peak | "
            "settling (2 %) [s] |"
        )
        lines.append("|---|---|---|---|---|---|")
        for valve in ("opov", "fpov"):
            s = step_response(model, power, mr, valve)
            for k in s.gain:
                t63 = f"{s.t63_s[k]:.3f}" if s.monotone[k] else "not monotone"
                peak = f"{s.peak[k]:+.4g} at {s.peak_s[k]:.3f} s"
                lines.append(
                    f"| {valve.upper()} | `{k}` | {s.gain[k]:+.4g} | {t63} | {peak} | "
                    f"{s.settling_s[k]:.3f} |"
                )
        lines.append("")
    return "\n".join(lines).rstrip()


def identification(out: dict) -> str:  # type: ignore[type-arg]
    """Results table of ``ssme-detect identify --json`` output ``out``."""
    outputs = ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")
    rows = [
        "| NRMSE on the validation profile | " + " | ".join(f"`{o}`" for o in outputs) + " |",
        "|---|" + "---|" * len(outputs),
    ]
    labels = {
        "model": "linked state-space model, free run (eqs. 9-10)",
        "filter": "linked filter (eqs. 7-8)",
        "persistence": "persistence y(n-1)",
        "global_linear": f"global linear N4SID, order {out['global_linear_order']}",
    }
    for key, label in labels.items():
        rows.append(
            f"| {label} | " + " | ".join(f"{out['nrmse'][key][o]:.4f}" for o in outputs) + " |"
        )
    comp = out["comparison"]
    if comp:
        rows.append(
            f"| paper's structure mu = {tuple(comp['indices'])}: model | "
            + " | ".join(f"{comp['nrmse']['model'][o]:.4f}" for o in outputs)
            + " |"
        )
        rows.append(
            f"| paper's structure mu = {tuple(comp['indices'])}: filter | "
            + " | ".join(f"{comp['nrmse']['filter'][o]:.4f}" for o in outputs)
            + " |"
        )
    r2 = [d["r2"] for d in out["regression"]]
    rows += [
        "",
        f"Observability indices selected by BIC: {tuple(out['selected_indices'])}; ridge level "
        f"{out['ridge']:g}; excitation amplitude {out['excitation_amplitude_deg']:g} deg (largest "
        "command deviation from trim on the paper profile: "
        + ", ".join(f"{v:.2f}" for v in out["tuning_command_deviation_deg"])
        + f" deg). Regressions: {len(r2)} quantities, median R^2 {sorted(r2)[len(r2) // 2]:.4f}, "
        f"lowest {min(r2):.4f}.",
    ]
    return "\n".join(rows)


def render_identification(text: str, out: dict) -> str:  # type: ignore[type-arg]
    """``text`` with its identification block replaced from ``out``."""
    pat = re.compile(r"(<!-- BEGIN identification -->\n)(.*?)(<!-- END identification -->)", re.S)
    if not pat.search(text):
        raise SystemExit("docs/identification.md has no block 'identification'")
    body = identification(out) + "\n"
    return pat.sub(lambda m: m.group(1) + body + m.group(3), text)


BLOCKS: dict[str, Callable[[], str]] = {
    "parameters": parameters,
    "calibration": calibration,
    "dynamics": dynamics,
    "thermo": thermo,
}


def render(text: str) -> str:
    """``text`` with every generated block replaced by what the code gives now."""
    for name, fn in BLOCKS.items():
        pat = re.compile(rf"(<!-- BEGIN {name} -->\n)(.*?)(<!-- END {name} -->)", re.S)
        if not pat.search(text):
            raise SystemExit(f"docs/engine.md has no block {name!r}")
        body = fn() + "\n"
        text = pat.sub(lambda m, body=body: m.group(1) + body + m.group(3), text)
    return text


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", action="store_true")
    g.add_argument("--check", action="store_true")
    args = ap.parse_args()
    text = DOC.read_text()
    new = render(text)
    if args.write:
        DOC.write_text(new)
        import json
        import tempfile

        from ssme_detect.cli import main as cli

        with tempfile.TemporaryDirectory() as d:
            cli(["identify", "--out", f"{d}/m.sdm", "--json", f"{d}/o.json"])
            out = json.loads(Path(f"{d}/o.json").read_text())
        IDENT_DOC.write_text(render_identification(IDENT_DOC.read_text(), out))
        return 0
    if new != text:
        print("docs/engine.md is out of date: run python scripts/docs_tables.py --write")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
