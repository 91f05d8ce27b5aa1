"""The tendon-force controller (eqs. 15-19), its simulated plant, faults, the Fig. 10 cycles and firmware tables.

One module per concern: ``controller`` (eqs. 15-19, fault detection, safe state), ``plant`` (the
simulated device, built from its own parameters, never from the controller's model), ``faults``
(what can be injected), ``cycles`` (the three motion cycles of Fig. 10 from the human model),
``simulate`` (the closed loop estimator -> eq. 15 -> eqs. 16-19 -> plant, and its metrics) and
``firmware`` (the tables a 1 kHz C loop needs).
"""

from .controller import ACTUATOR_FORCE_N, ControlOutput, TendonForceController
from .cycles import CYCLES, Cycle, synthesize_cycle
from .faults import FAULT_KINDS, Fault, parse_fault
from .firmware import FirmwareTables, firmware_tables, write_tables
from .chain import CHAIN_MU, wrap_angle
from .plant import Plant, PlantRun, plant_belt_force
from .simulate import SimulationResult, simulate, simulate_signals

__all__ = [
    "ACTUATOR_FORCE_N",
    "ControlOutput",
    "TendonForceController",
    "CYCLES",
    "Cycle",
    "synthesize_cycle",
    "FAULT_KINDS",
    "Fault",
    "parse_fault",
    "FirmwareTables",
    "firmware_tables",
    "write_tables",
    "CHAIN_MU",
    "Plant",
    "PlantRun",
    "plant_belt_force",
    "wrap_angle",
    "SimulationResult",
    "simulate",
    "simulate_signals",
]
