"""The "your own plant" tutorial (docs/tutorial-own-plant.md) on the Silverbox data, end to end.

Silverbox (Wigren & Schoukens 2013; ../shared/data/silverbox/README.md) is an electronic
circuit that behaves as a mass-spring-damper with a hardening spring, sampled at 610.35 Hz.
This script cuts its record into runs (the ten multisine realisations and the "arrow" test
whose amplitude grows along the record), writes them as CSV files with a time column as a
user's data folder would hold them, and runs the three commands of the tutorial:

    ssme-detect identify  --data DIR/train --inputs force_v --outputs displacement_v --out model.sdm
    ssme-detect calibrate --model model.sdm --data DIR/normal --detector chi2 --rate 0.01 \
        --per sample --out chi2.sdm
    ssme-detect detect    --model model.sdm --detector chi2.sdm --data DIR/test --json test.json
    ssme-detect gap       --real DIR/gap --model plant:model.sdm --json gap.json --report gap
    ssme-detect benchmark-plant --model model.sdm --faults sensor:displacement_v:0.003,... \
        --noise SD --amplitude SD_U --residual filter|model --json bench-filter.json

It prints the figures the tutorial quotes and writes them to ``--json``. Run it as
``python scripts/own_plant_tutorial.py --data ../shared/data/silverbox --out build/tutorial``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

FS = 1e7 / 2**14  # Hz, the Silverbox sampling frequency (README)
ARROW_END = 40_600  # the arrow test: samples 0 .. about 40,600 (README)
MULTISINE_START = 40_650
N_MULTISINE = 10


GAP_PIECES = 6  # the gap step's runs: the arrow test cut into six pieces end to end ...
GAP_LENGTH = ARROW_END // GAP_PIECES  # ... of 6,766 samples (11 s), of growing amplitude


def write_runs(data: Path, out: Path) -> dict[str, list[str]]:
    """The user's data folders: train (4 multisines), normal (3), test (3), arrow (1), and
    gap (the arrow in 6 pieces, end to end)."""
    raw = pd.read_csv(data / "SNLS80mV.csv", usecols=["V1", "V2"])
    u = raw["V1"].to_numpy(dtype=np.float64)
    y = raw["V2"].to_numpy(dtype=np.float64)
    length = (u.size - MULTISINE_START) // N_MULTISINE
    pieces = {"arrow": (0, ARROW_END)}
    for k in range(N_MULTISINE):
        start = MULTISINE_START + k * length
        pieces[f"multisine{k}"] = (start, start + length)
    groups = {
        "train": [f"multisine{k}" for k in range(4)],
        "normal": [f"multisine{k}" for k in range(4, 7)],
        "test": [f"multisine{k}" for k in range(7, 10)],
        "arrow": ["arrow"],
    }
    starts = np.arange(GAP_PIECES) * GAP_LENGTH
    for i, start in enumerate(starts):
        pieces[f"arrow{i}"] = (int(start), int(start) + GAP_LENGTH)
    groups["gap"] = [f"arrow{i}" for i in range(GAP_PIECES)]
    for folder, names in groups.items():
        (out / folder).mkdir(parents=True, exist_ok=True)
        for name in names:
            a, b = pieces[name]
            frame = pd.DataFrame(
                {"t_s": np.arange(b - a) / FS, "force_v": u[a:b], "displacement_v": y[a:b]}
            )
            frame.to_csv(out / folder / f"{name}.csv", index=False)
    return groups


def write_excerpt(data: Path, out: Path, n: int = 2500) -> None:
    """The small excerpt the tests carry (tests/data/silverbox_excerpt/README.md)."""
    raw = pd.read_csv(data / "SNLS80mV.csv", usecols=["V1", "V2"])
    u, y = raw["V1"].to_numpy(), raw["V2"].to_numpy()
    length = (u.size - MULTISINE_START) // N_MULTISINE
    start = {k: MULTISINE_START + k * length for k in (0, 1, 4, 5)}
    pieces = {
        "train/multisine0": start[0],
        "train/multisine1": start[1],
        "normal/multisine4": start[4],
        "normal/multisine5": start[5],
        "arrow/arrow_end": ARROW_END - n,
    }
    for name, a in pieces.items():
        path = out / f"{name}.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        frame = pd.DataFrame(
            {
                "t_s": np.round(np.arange(n) / FS, 7),
                "force_v": u[a : a + n],
                "displacement_v": y[a : a + n],
            }
        )
        frame.to_csv(path, index=False, float_format="%.7g")


def run(data: Path, out: Path) -> dict[str, object]:
    """Write the runs, run the three commands, and gather the figures."""
    from ssme_detect.cli import main

    groups = write_runs(data, out)
    model, chi2, mewma = out / "model.sdm", out / "chi2.sdm", out / "mewma.sdm"
    quiet = ["--quiet"]

    def cli(*argv: str) -> None:
        code = main([*argv, *quiet])
        if code != 0:
            raise SystemExit(f"ssme-detect {' '.join(argv)} exited with {code}")

    cli(
        "identify",
        "--data",
        str(out / "train"),
        "--inputs",
        "force_v",
        "--outputs",
        "displacement_v",
        "--out",
        str(model),
        "--json",
        str(out / "identify.json"),
    )
    cli(
        "calibrate",
        "--model",
        str(model),
        "--data",
        str(out / "normal"),
        "--detector",
        "chi2",
        "--rate",
        "0.01",
        "--per",
        "sample",
        "--out",
        str(chi2),
        "--json",
        str(out / "chi2.json"),
    )
    cli(
        "calibrate",
        "--model",
        str(model),
        "--data",
        str(out / "normal"),
        "--detector",
        "mewma",
        "--rate",
        "0.01",
        "--per",
        "sample",
        "--out",
        str(mewma),
        "--json",
        str(out / "mewma.json"),
    )
    figures: dict[str, object] = {"groups": groups}
    ident = json.loads((out / "identify.json").read_text())
    figures["identify"] = {k: ident[k] for k in ("indices", "search", "spectral_radius", "nrmse")}
    figures["dt_s"] = ident["records"]["dt_s"]
    for name, det in (("chi2", chi2), ("mewma", mewma)):
        res = {}
        for folder in ("test", "arrow"):
            target = out / f"{name}-{folder}.json"
            cli(
                "detect",
                "--model",
                str(model),
                "--detector",
                str(det),
                "--data",
                str(out / folder),
                "--json",
                str(target),
            )
            runs = json.loads(target.read_text())["runs"]
            alarms = sum(len(r["alarms"]) for r in runs)
            samples = sum(r["n_samples"] for r in runs)
            entry: dict[str, object] = {"alarm_fraction": alarms / samples, "samples": samples}
            if folder == "arrow":  # the error of the linear model grows with the amplitude
                hits = np.asarray(runs[0]["alarms"], dtype=np.int64)
                n = runs[0]["n_samples"]
                quarters = np.histogram(hits, bins=4, range=(0, n))[0] / (n / 4)
                entry["alarm_fraction_by_quarter"] = [round(float(q), 4) for q in quarters]
            res[folder] = entry
        figures[name] = res
    with contextlib.redirect_stdout(io.StringIO()):  # its report goes to gap-report/gap.md
        cli(
            "gap",
            "--real",
            str(out / "gap"),
            "--model",
            f"plant:{model}",
            "--json",
            str(out / "gap.json"),
            "--report",
            str(out / "gap-report"),
        )
    gap = json.loads((out / "gap.json").read_text())
    where = gap["where"]
    bins = where["regions"]["displacement_v"]
    amp = where["amplitudes"]["displacement_v"]["bins"]
    loc = where["localisation"]
    best = gap["ranking"][0]
    figures["gap"] = {
        "verdict": gap["verdict"],
        "verdict_channel": gap["verdict_channel"],
        "heldout_runs": gap["heldout_runs"],
        "nrmse": where["channels"]["displacement_v"],
        "nrmse_by_run": {k: round(v["nrmse"][0], 4) for k, v in where["runs"].items()},
        "nrmse_by_level_quartile": [round(b["nrmse"][0], 4) for b in bins],
        "nrmse_by_amplitude_quartile": [round(b["nrmse"][0], 4) for b in amp],
        "where": {k: loc[k] for k in ("dimension", "variable", "group", "share", "text")},
        "best": {k: best[k] for k in ("effect", "channel", "params", "shrink_ratio", "leftover")},
        "heldout_nrmse": [
            gap["how_much"]["nrmse_before"]["displacement_v"],
            gap["how_much"]["nrmse_after"]["displacement_v"],
        ],
    }
    figures["benchmark"] = benchmark_step(out, model, cli)
    return figures


def benchmark_step(out: Path, model: Path, cli: Any) -> dict[str, object]:
    """The detectors on faults injected into the identified model itself, at 1 % per sample.

    The sensor noise is the filter residual's standard deviation on the normal runs (the
    model's error included, so on the safe side), the excitation the input's standard
    deviation there; the faults are a sensor step of 0.003 V (about 3.4 noise SDs) and an
    actuator step of 0.005 V (about a quarter of the input's SD).
    """
    from ssme_detect.workflow import load_plant_model

    pm = load_plant_model(model)
    normal = pm.read_records(out / "normal")
    sd = float(np.nanstd(pm.residuals(normal, "filter")))
    amp = float(np.nanstd(normal.u))
    faults = "sensor:displacement_v:0.003,actuator:force_v:0.005"
    res: dict[str, object] = {"noise_sd": sd, "amplitude": amp, "faults": faults}
    for residual in ("filter", "model"):
        target = out / f"bench-{residual}.json"
        with contextlib.redirect_stdout(io.StringIO()):
            cli(
                "benchmark-plant",
                "--model",
                str(model),
                "--faults",
                faults,
                "--noise",
                f"{sd:.6g}",
                "--amplitude",
                f"{amp:.6g}",
                "--runs",
                "10",
                "--samples",
                "2000",
                "--residual",
                residual,
                "--json",
                str(target),
            )
        doc = json.loads(target.read_text())
        res[residual] = {
            d["detector"]: {
                "false_alarms_per_sample": round(d["false_alarms"]["per_sample"], 4),
                **{
                    label: [f["missed"], f["median_delay_samples"]]
                    for label, f in d["faults"].items()
                },
            }
            for d in doc["detectors"]
        }
    return res


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data/silverbox"))
    parser.add_argument("--out", type=Path, default=Path("build/tutorial"))
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if not (args.data / "SNLS80mV.csv").is_file():
        print(f"no Silverbox data at {args.data} (see its README for the source)", file=sys.stderr)
        return 2
    figures = run(args.data, args.out)
    text = json.dumps(figures, indent=2)
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
