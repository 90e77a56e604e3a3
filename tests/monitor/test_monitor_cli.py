"""``ssme-detect monitor`` on every source: a recorded run, standard input, a growing file, a
socket; pacing, heartbeats, checkpoints across a restart, and bad input named.

The plant is Silverbox (real measurements; its model and detector from the command line,
``conftest.py``), so these also show the command serving a plant that is not the SSME.
"""

from __future__ import annotations

import io
import json
import socket
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from ssme_detect.cli import main
from ssme_detect.monitor import Columns, Monitor, plant_chain
from ssme_detect.monitor.runner import Runner
from ssme_detect.workflow import load_plant_detector, load_plant_model


def _plant(sb: dict[str, Path]) -> list[str]:
    return ["--model", str(sb["model"]), "--detector", str(sb["detector"])]


def _events(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _alarms(ev: list[dict[str, Any]]) -> list[int]:
    return [e["sample"] for e in ev if e["event"] == "alarm"]


@pytest.fixture(scope="module")
def replayed(silverbox: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> list[Any]:
    out = tmp_path_factory.mktemp("replay") / "ev.jsonl"
    argv = ["monitor", "--replay", str(silverbox["arrow"]), *_plant(silverbox)]
    assert main([*argv, "--events", str(out), "--heartbeat", "1", "--quiet"]) == 0
    return _events(out)


def test_a_replay_writes_start_alarms_heartbeats_and_end(replayed: list[Any]) -> None:
    kinds = [e["event"] for e in replayed]
    assert kinds[0] == "start"
    assert kinds[-2:] == ["end", "heartbeat"]
    assert kinds.count("alarm") > 20
    beats = [e for e in replayed if e["event"] == "heartbeat"]
    assert len(beats) >= 3  # 4.1 s of data, one per data second, and the last one
    assert sum(b["latency_ms"]["n"] for b in beats) == 2500  # every sample timed once
    assert all(b["latency_ms"]["p99"] >= b["latency_ms"]["p50"] > 0 for b in beats)
    (end,) = [e for e in replayed if e["event"] == "end"]
    assert end["samples"] == 2500
    assert end["alarms"] == kinds.count("alarm")


def test_standard_input_gives_the_replays_events(
    silverbox: dict[str, Path], replayed: list[Any], tmp_path: Path, monkeypatch: Any
) -> None:
    monkeypatch.setattr("sys.stdin", io.StringIO(silverbox["arrow"].read_text()))
    out = tmp_path / "ev.jsonl"
    assert main(["monitor", *_plant(silverbox), "--events", str(out), "--quiet"]) == 0
    assert _alarms(_events(out)) == _alarms(replayed)


def test_json_lines_and_malformed_lines(silverbox: dict[str, Path], tmp_path: Path,
                                        monkeypatch: Any) -> None:  # fmt: skip
    rows = silverbox["arrow"].read_text().splitlines()
    head = rows[0].split(",")
    lines = [
        json.dumps(dict(zip(head, map(float, r.split(",")), strict=True))) for r in rows[1:200]
    ]
    lines[50] = '{"t_s": "soon"'  # broken JSON
    lines[60] = "1,2,3"  # a CSV row, no header: taken for one, and refused
    lines[70] = json.dumps({"force_v": 0.1})  # no time
    monkeypatch.setattr("sys.stdin", io.StringIO("\n".join(lines) + "\n"))
    out = tmp_path / "ev.jsonl"
    assert main(["monitor", *_plant(silverbox), "--events", str(out), "--quiet"]) == 0
    ev = _events(out)
    bad = [e for e in ev if e["event"] == "malformed"]
    assert [b["reason"][:8] for b in bad] == ["not JSON", "the head", "no time "]
    assert sum(e["event"] == "gap" for e in ev) == 3  # each bad line is a missing sample
    (end,) = [e for e in ev if e["event"] == "end"]
    assert end["samples"] == 199 - 3


def test_a_file_still_being_written_is_followed(
    silverbox: dict[str, Path], replayed: list[Any], tmp_path: Path
) -> None:
    text = silverbox["arrow"].read_text().splitlines(keepends=True)
    live = tmp_path / "live.csv"
    live.write_text("")

    def writer() -> None:
        with live.open("a") as fh:
            for k in range(0, len(text), 250):
                fh.write("".join(text[k : k + 250]))
                fh.flush()
                time.sleep(0.05)

    th = threading.Thread(target=writer)
    th.start()
    out = tmp_path / "ev.jsonl"
    argv = ["monitor", "--follow", str(live), *_plant(silverbox), "--idle", "1.5"]
    assert main([*argv, "--events", str(out), "--quiet"]) == 0
    th.join()
    assert _alarms(_events(out)) == _alarms(replayed)


def test_a_socket_accepts_streams(
    silverbox: dict[str, Path], replayed: list[Any], tmp_path: Path
) -> None:
    out = tmp_path / "ev.jsonl"
    argv = ["monitor", "--listen", "127.0.0.1:0", "--max-connections", "1", *_plant(silverbox)]
    code: list[int] = []
    th = threading.Thread(target=lambda: code.append(main([*argv, "--events", str(out), "-q"])))
    th.start()
    port = None
    for _ in range(400):
        if out.exists() and out.read_text():
            port = json.loads(out.read_text().splitlines()[0])["port"]
            break
        time.sleep(0.025)
    assert port is not None
    with socket.create_connection(("127.0.0.1", port)) as conn:
        conn.sendall(silverbox["arrow"].read_bytes())
    th.join(timeout=60)
    assert code == [0]
    ev = _events(out)
    assert ev[0]["event"] == "listening"
    assert _alarms(ev) == _alarms(replayed)


def test_a_stopped_monitor_resumes_from_its_checkpoint(
    silverbox: dict[str, Path], replayed: list[Any], tmp_path: Path, monkeypatch: Any
) -> None:
    lines = silverbox["arrow"].read_text().splitlines(keepends=True)
    ckpt, out = tmp_path / "mon.ckpt", tmp_path / "ev.jsonl"
    monkeypatch.setattr("sys.stdin", io.StringIO("".join(lines[:1301])))  # header + 1300
    argv = ["monitor", *_plant(silverbox), "--checkpoint", str(ckpt), "--events", str(out), "-q"]
    assert main(argv) == 0
    monkeypatch.setattr("sys.stdin", io.StringIO("".join(lines)))  # the source starts over
    assert main(argv) == 0
    ev = _events(out)
    (resumed,) = [e for e in ev if e["event"] == "resumed"]
    assert resumed["sample"] == 1300
    assert resumed["already_seen"] == 1300
    assert _alarms(ev) == _alarms(replayed)


def test_a_replay_is_paced_by_its_time_stamps(silverbox: dict[str, Path]) -> None:
    chain = plant_chain(
        load_plant_model(silverbox["model"]), load_plant_detector(silverbox["detector"])
    )
    now = [0.0]
    waits: list[float] = []

    def sleep(s: float) -> None:
        waits.append(s)
        now[0] += s

    runner = Runner(Monitor(chain), lambda _l: None, speed=2.0, clock=lambda: now[0], sleep=sleep)
    lines = silverbox["arrow"].read_text().splitlines()[:101]
    runner.lines(Columns(chain.inputs, chain.outputs), lines)
    t = [float(r.split(",")[0]) for r in lines[1:]]
    assert now[0] == pytest.approx((t[-1] - t[0]) / 2.0)  # half the data's time at speed 2
    assert len(waits) == 99


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--speed", "fast", "--replay", "X"], "--speed must be 'max' or a number"),
        (["--speed", "2"], "--speed paces a --replay"),
        (["--listen", "nowhere"], "--listen must be HOST:PORT"),
        (["--replay", "X", "--follow", "Y"], "give one source"),
        (["--replay", "missing.csv"], "--replay: 'missing.csv' is not a file"),
        (["--late", "-1"], "--late must be a number of seconds > 0"),
    ],
)
def test_bad_options_are_named(
    silverbox: dict[str, Path], args: list[str], message: str, capsys: Any, tmp_path: Path,
    monkeypatch: Any,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    (tmp_path / "X").write_text("t_s\n")
    assert main(["monitor", *args, *_plant(silverbox)]) == 2
    assert message in capsys.readouterr().err


def test_outputs_never_overwrite_inputs_and_plants_need_a_detector(
    silverbox: dict[str, Path], capsys: Any, tmp_path: Path
) -> None:
    rep = silverbox["arrow"]
    assert main(["monitor", "--replay", str(rep), *_plant(silverbox), "--events", str(rep)]) == 2
    assert "--events must not be the file given as --replay" in capsys.readouterr().err
    det = str(silverbox["detector"])
    assert main(["monitor", "--replay", str(rep), *_plant(silverbox), "--checkpoint", det]) == 2
    assert "--checkpoint must not be the file given as --detector" in capsys.readouterr().err
    assert main(["monitor", "--replay", str(rep), "--model", str(silverbox["model"])]) == 2
    assert "--model needs --detector" in capsys.readouterr().err
    ckpt = tmp_path / "c.ckpt"
    ckpt.write_bytes(b"not a checkpoint")
    assert main(["monitor", "--replay", str(rep), *_plant(silverbox), "--checkpoint",
                 str(ckpt)]) == 2  # fmt: skip
    assert "c.ckpt" in capsys.readouterr().err


def test_inspect_verifies_a_checkpoint_and_the_plant_files(
    silverbox: dict[str, Path], tmp_path: Path, monkeypatch: Any
) -> None:
    ckpt = tmp_path / "mon.ckpt"
    monkeypatch.setattr("sys.stdin", io.StringIO(silverbox["arrow"].read_text()))
    assert main(["monitor", *_plant(silverbox), "--checkpoint", str(ckpt), "-q"]) == 0
    for path, schema in (
        (ckpt, "ssme-detect/monitor-checkpoint/1"),
        (silverbox["model"], "ssme-detect/plant-model/1"),
        (silverbox["detector"], "ssme-detect/plant-detector/1"),
    ):
        out = tmp_path / "inspect.json"
        assert main(["inspect", str(path), "--json", str(out), "-q"]) == 0
        info = json.loads(out.read_text())
        assert info["schema"] == schema
    assert info["arrays"]  # the detector's members, as arrays
