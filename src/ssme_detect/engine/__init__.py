"""The nonlinear SSME powerhead model: "the unknown process" of Duyar & Merrill.

A lumped-parameter transient model of the staged-combustion cycle's high-pressure
core: HPFTP and HPOTP rotors, fuel and oxidizer preburners, hot-gas manifold and main
chamber as gas volumes, a quasi-static liquid network with affinity-law pumps, valve
actuators, a 50 Hz Pc/MR controller, faults and a sensor layer. See docs/engine.md.
"""

from ssme_detect.engine.analysis import Linearization, StepResponse, linearize, step_response
from ssme_detect.engine.channels import (
    COMMAND_INPUTS,
    PAPER_OUTPUTS,
    SAMPLE_INTERVAL_S,
    SCHEDULE_NAMES,
)
from ssme_detect.engine.faults import FAULT_MODES, Fault, FaultMode, parse_fault, parse_faults
from ssme_detect.engine.model import EngineModel, default_engine
from ssme_detect.engine.parameters import EngineParameters, calibrate, parameter_table
from ssme_detect.engine.plant import SSMEPlant
from ssme_detect.engine.profiles import (
    CommandHistory,
    RequestProfile,
    flight_profile,
    paper_profile,
    steady_profile,
)
from ssme_detect.engine.sensors import DEFAULT_NOISE, SensorModel
from ssme_detect.engine.simulate import (
    COLUMNS,
    ControllerSettings,
    IntegratorSettings,
    Scenario,
    nominal_commands,
    nominal_demands,
    simulate,
    simulate_batch,
)
from ssme_detect.engine.thermo import ThermoTable, load_thermo_table
from ssme_detect.engine.trim import MR_RANGE, POWER_RANGE, TrimPoint, steady_state, trim

__all__ = [
    "COLUMNS",
    "COMMAND_INPUTS",
    "DEFAULT_NOISE",
    "FAULT_MODES",
    "MR_RANGE",
    "PAPER_OUTPUTS",
    "POWER_RANGE",
    "SAMPLE_INTERVAL_S",
    "SCHEDULE_NAMES",
    "CommandHistory",
    "ControllerSettings",
    "EngineModel",
    "EngineParameters",
    "Fault",
    "FaultMode",
    "IntegratorSettings",
    "Linearization",
    "RequestProfile",
    "SSMEPlant",
    "Scenario",
    "SensorModel",
    "StepResponse",
    "ThermoTable",
    "TrimPoint",
    "calibrate",
    "default_engine",
    "flight_profile",
    "linearize",
    "load_thermo_table",
    "nominal_commands",
    "nominal_demands",
    "paper_profile",
    "parameter_table",
    "parse_fault",
    "parse_faults",
    "simulate",
    "simulate_batch",
    "steady_profile",
    "steady_state",
    "step_response",
    "trim",
]
