"""The SSME's channels at the boundary of the engine, and its sample interval: defined once.

Every SSME module takes these from here; generic code never uses them (it takes names and the
sample interval from the user's data).
"""

from __future__ import annotations

__all__ = ["COMMAND_INPUTS", "PAPER_OUTPUTS", "SAMPLE_INTERVAL_S", "SCHEDULE_NAMES"]

SAMPLE_INTERVAL_S = 0.04
"""The paper's sample interval [s] (25 Hz)."""

COMMAND_INPUTS = ("opov_cmd_deg", "fpov_cmd_deg")
"""The inputs of the identified models: the OPOV and FPOV commands [deg]."""

PAPER_OUTPUTS = ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")
"""The paper's four measurements: chamber pressure, mixture ratio, HPFT and HPOT speeds."""

SCHEDULE_NAMES = ("power_pct", "mr")
"""The scheduling variables of the linked model: the requested power level and MR."""
