"""Fault modes of the engine model, their specification strings and their effects.

A fault is written ``<mode>[:<arg>...][@<onset s>]``, e.g. ``opov-stuck:47.5``,
``fpov-stuck:55@2.0``, ``opov-frozen@3``, ``sensor-bias:pc_psia:15@2`` or
``hpft-efficiency:0.05@1``; the onset defaults to 0 s. :data:`FAULT_MODES` lists every
mode with its arguments and units (``ssme-detect faults`` prints it).

Engine faults act inside the integration (:mod:`ssme_detect.engine.dynamics`):

* ``*-stuck:SEV`` -- the paper's stuck valve: the position may not move above the
  severity ``SEV``, and moves as commanded below it; a valve above ``SEV`` at onset is
  driven down to it at the actuator's rate. The fault *binds* when the command first
  exceeds the severity (detection delays count from then).
* ``*-frozen`` -- hydraulic lockup: the valve holds its position from the onset.
* ``*-drift:RATE`` -- the valve's command drifts at ``RATE`` deg/s from the onset.
* ``hpft-efficiency:LOSS`` / ``hpot-efficiency:LOSS`` -- turbine efficiency multiplied
  by ``1 - LOSS``.
* ``fuel-leak:FRAC`` / ``ox-leak:FRAC`` -- an orifice from the HPFTP (HPOTP main-pump)
  discharge to ambient, sized to pass ``FRAC`` of the design pump flow at the design
  discharge pressure.

Sensor faults act on the sampled outputs (:mod:`ssme_detect.engine.sensors`):
``sensor-bias:CHANNEL:VALUE`` adds ``VALUE`` (channel units) from the onset,
``sensor-drift:CHANNEL:RATE`` adds ``RATE * (t - onset)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import FaultSpecError, describe
from ssme_detect.engine import layout as L

__all__ = [
    "FAULT_MODES",
    "SENSOR_CHANNELS",
    "Fault",
    "FaultArg",
    "FaultMode",
    "bind_time",
    "fault_vector",
    "parse_fault",
    "parse_faults",
]

# channels a sensor fault may name: every sampled output except valve positions
SENSOR_CHANNELS = tuple(
    n for n in L.AUX_NAMES if not n.endswith("_pos_deg") and n != "ccv_pos_frac"
)


@dataclass(frozen=True)
class FaultArg:
    """One argument of a fault mode: name, unit and admissible range."""

    name: str
    unit: str
    lo: float
    hi: float


@dataclass(frozen=True)
class FaultMode:
    """A fault mode: its name, arguments, whether it acts on a sensor, and a description."""

    name: str
    args: tuple[FaultArg, ...]
    sensor: bool
    description: str

    @property
    def usage(self) -> str:
        """The specification syntax, e.g. ``opov-stuck:<severity deg>[@onset s]``."""
        parts = [self.name]
        if self.sensor:
            parts.append("<channel>")
        parts += [f"<{a.name} {a.unit}>" for a in self.args]
        return ":".join(parts) + "[@<onset s>]"


_VALVE = (0.0, 90.0)
FAULT_MODES: dict[str, FaultMode] = {
    m.name: m
    for m in (
        FaultMode(
            "opov-stuck",
            (FaultArg("severity", "deg", *_VALVE),),
            False,
            "OPOV may not move above the severity angle (Duyar & Merrill)",
        ),
        FaultMode(
            "fpov-stuck",
            (FaultArg("severity", "deg", *_VALVE),),
            False,
            "FPOV may not move above the severity angle (Duyar & Merrill)",
        ),
        FaultMode("opov-frozen", (), False, "OPOV hydraulic lockup: holds its position"),
        FaultMode("fpov-frozen", (), False, "FPOV hydraulic lockup: holds its position"),
        FaultMode(
            "opov-drift",
            (FaultArg("rate", "deg/s", -20.0, 20.0),),
            False,
            "OPOV command drifts at a constant rate",
        ),
        FaultMode(
            "fpov-drift",
            (FaultArg("rate", "deg/s", -20.0, 20.0),),
            False,
            "FPOV command drifts at a constant rate",
        ),
        FaultMode(
            "hpft-efficiency",
            (FaultArg("loss", "fraction", 0.0, 0.5),),
            False,
            "HPFTP turbine efficiency loss",
        ),
        FaultMode(
            "hpot-efficiency",
            (FaultArg("loss", "fraction", 0.0, 0.5),),
            False,
            "HPOTP turbine efficiency loss",
        ),
        FaultMode(
            "fuel-leak",
            (FaultArg("fraction", "of design flow", 0.0, 0.2),),
            False,
            "fuel leak to ambient downstream of the HPFTP",
        ),
        FaultMode(
            "ox-leak",
            (FaultArg("fraction", "of design flow", 0.0, 0.2),),
            False,
            "oxidizer leak to ambient downstream of the HPOTP main pump",
        ),
        FaultMode(
            "sensor-bias",
            (FaultArg("bias", "channel units", -1e9, 1e9),),
            True,
            "constant bias on one sensor",
        ),
        FaultMode(
            "sensor-drift",
            (FaultArg("rate", "channel units/s", -1e9, 1e9),),
            True,
            "linear drift of one sensor",
        ),
    )
}


@dataclass(frozen=True)
class Fault:
    """A parsed fault: mode, arguments, onset [s], and the channel of a sensor fault."""

    mode: str
    args: tuple[float, ...] = ()
    onset_s: float = 0.0
    channel: str | None = None

    def __post_init__(self) -> None:
        spec = FAULT_MODES.get(self.mode)
        if spec is None:
            raise FaultSpecError(
                f"fault mode must be one of {sorted(FAULT_MODES)}; got {describe(self.mode)}"
            )
        if len(self.args) != len(spec.args):
            raise FaultSpecError(
                f"fault {self.mode!r} takes {len(spec.args)} argument(s) "
                f"({', '.join(a.name for a in spec.args) or 'none'}); got {len(self.args)}"
            )
        for a, v in zip(spec.args, self.args, strict=True):
            if not (math.isfinite(v) and a.lo <= v <= a.hi):
                raise FaultSpecError(
                    f"fault {self.mode!r} argument {a.name} must be in [{a.lo:g}, {a.hi:g}] "
                    f"{a.unit}; got {describe(v)}"
                )
        if not (math.isfinite(self.onset_s) and self.onset_s >= 0.0):
            raise FaultSpecError(
                f"fault {self.mode!r} onset must be a finite time >= 0 s; got "
                f"{describe(self.onset_s)}"
            )
        if spec.sensor:
            if self.channel not in SENSOR_CHANNELS:
                raise FaultSpecError(
                    f"fault {self.mode!r} channel must be one of {list(SENSOR_CHANNELS)}; "
                    f"got {describe(self.channel)}"
                )
        elif self.channel is not None:
            raise FaultSpecError(
                f"fault {self.mode!r} takes no channel; got {describe(self.channel)}"
            )

    @property
    def spec(self) -> str:
        """The canonical specification string of this fault."""
        parts = [self.mode]
        if self.channel is not None:
            parts.append(self.channel)
        parts += [_num(v) for v in self.args]
        return ":".join(parts) + (f"@{_num(self.onset_s)}" if self.onset_s else "")

    @property
    def is_sensor(self) -> bool:
        """Whether the fault acts on a sensor (the sampled outputs)."""
        return FAULT_MODES[self.mode].sensor


def _num(v: float) -> str:
    """Shortest text that reads back as exactly ``v`` (``45``, ``47.5``, ``0.05``)."""
    return np.format_float_positional(v, trim="-")


def parse_fault(spec: str | Fault) -> Fault:
    """Parse ``<mode>[:<arg>...][@<onset s>]`` into a :class:`Fault`.

    Raises
    ------
    FaultSpecError
        On an unknown mode, a wrong number of arguments, a value out of range or a
        malformed string; the message shows the mode's usage.
    """
    if isinstance(spec, Fault):
        return spec
    if not isinstance(spec, str) or not spec.strip():
        raise FaultSpecError(
            f"fault must be a string like 'opov-stuck:47.5@2'; got {describe(spec)}"
        )
    text = spec.strip()
    body, _, onset_txt = text.partition("@")
    parts = body.split(":")
    mode = parts[0]
    if mode not in FAULT_MODES:
        raise FaultSpecError(
            f"fault mode must be one of {sorted(FAULT_MODES)}; got {describe(mode)} in {text!r}"
        )
    m = FAULT_MODES[mode]
    rest = parts[1:]
    channel = None
    if m.sensor:
        if not rest:
            raise FaultSpecError(f"fault {text!r}: expected {m.usage}")
        channel, rest = rest[0], rest[1:]
    try:
        args = tuple(float(a) for a in rest)
        onset = float(onset_txt) if onset_txt else 0.0
    except ValueError:
        raise FaultSpecError(f"fault {text!r}: expected {m.usage}") from None
    if len(args) != len(m.args):
        raise FaultSpecError(f"fault {text!r}: expected {m.usage}")
    return Fault(mode=mode, args=args, onset_s=onset, channel=channel)


def parse_faults(specs: Iterable[str | Fault] | str | Fault | None) -> tuple[Fault, ...]:
    """Parse several faults; refuses two engine faults of the same mode."""
    if specs is None:
        return ()
    if isinstance(specs, str | Fault):
        specs = [specs]
    if not isinstance(specs, Iterable) or isinstance(specs, bytes | Mapping):
        raise FaultSpecError(
            "faults must be a fault string like 'opov-stuck:47.5@2', a Fault, or a sequence "
            f"of them; got {describe(specs)}"
        )
    out = tuple(parse_fault(s) for s in specs)
    seen: set[str] = set()
    for f in out:
        if not f.is_sensor:
            if f.mode in seen:
                raise FaultSpecError(
                    f"fault mode {f.mode!r} given twice; give each engine fault once"
                )
            seen.add(f.mode)
    return out


_SLOTS: dict[str, tuple[int, int]] = {
    "opov-stuck": (L.F_OPOV_STUCK, L.F_OPOV_STUCK_T),
    "fpov-stuck": (L.F_FPOV_STUCK, L.F_FPOV_STUCK_T),
    "opov-frozen": (-1, L.F_OPOV_FROZEN_T),
    "fpov-frozen": (-1, L.F_FPOV_FROZEN_T),
    "opov-drift": (L.F_OPOV_DRIFT, L.F_OPOV_DRIFT_T),
    "fpov-drift": (L.F_FPOV_DRIFT, L.F_FPOV_DRIFT_T),
    "hpft-efficiency": (L.F_HPFT_EFF, L.F_HPFT_EFF_T),
    "hpot-efficiency": (L.F_HPOT_EFF, L.F_HPOT_EFF_T),
    "fuel-leak": (L.F_FUEL_LEAK, L.F_FUEL_LEAK_T),
    "ox-leak": (L.F_OX_LEAK, L.F_OX_LEAK_T),
}


def fault_vector(faults: Sequence[Fault]) -> np.ndarray:
    """The kernel's fault row (``layout.F_*``) for the engine faults in ``faults``.

    Absent faults have an infinite onset (and an infinite stuck severity), so they never
    act. Sensor faults are ignored here; they act on the sampled outputs.
    """
    v = np.zeros(L.N_FAULT)
    for _, t_slot in _SLOTS.values():
        v[t_slot] = math.inf
    v[L.F_OPOV_STUCK] = math.inf
    v[L.F_FPOV_STUCK] = math.inf
    for f in faults:
        if f.is_sensor:
            continue
        a_slot, t_slot = _SLOTS[f.mode]
        if a_slot >= 0:
            v[a_slot] = f.args[0]
        v[t_slot] = f.onset_s
    return v


def bind_time(fault: Fault, t_cmd: np.ndarray, cmd_deg: np.ndarray) -> float | None:
    """Time [s] at which a fault starts to act on the engine, or None if it never does.

    For a stuck valve this is the first time at or after the onset at which the command
    in force exceeds the severity (the onset itself if the command in force then is
    already above it); every other fault acts from its onset.

    Parameters
    ----------
    fault
        The fault.
    t_cmd, cmd_deg
        Tick times and the commands of the faulted valve (for stuck faults).
    """
    if not fault.mode.endswith("-stuck"):
        return fault.onset_s
    sev = fault.args[0]
    # the command in force at the onset is that of the last tick at or before it
    first = max(int(np.searchsorted(t_cmd, fault.onset_s + 1e-12, side="right")) - 1, 0)
    hit = np.nonzero(cmd_deg[first:] > sev)[0]
    if hit.size == 0:
        return None
    return max(float(t_cmd[first + hit[0]]), fault.onset_s)
