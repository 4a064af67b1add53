"""Fault insertion between the nodes: fault specs, the ``faultbus`` interface, the orchestrator's env,
and reading back what the inserters did (``hil.faults.journal``).

May import: :mod:`hil.bus`, ``firmware_py``, python-can, cantools. Not :mod:`hil.control`
or :mod:`hil.logs` (its siblings) nor anything above.
"""

from hil.faults.bus import FaultBus
from hil.faults.env import fault_env, faults_for_node
from hil.faults.inserter import FaultInserter, FaultLog
from hil.faults.spec import (
    KINDS,
    ORCHESTRATION_KINDS,
    TX_KINDS,
    Fault,
    FaultSpecError,
    faults_from_toml,
    parse_fault,
    parse_faults,
    read_faults_file,
    write_faults_file,
)

__all__ = [
    "KINDS",
    "ORCHESTRATION_KINDS",
    "TX_KINDS",
    "Fault",
    "FaultBus",
    "FaultInserter",
    "FaultLog",
    "FaultSpecError",
    "fault_env",
    "faults_for_node",
    "faults_from_toml",
    "parse_fault",
    "parse_faults",
    "read_faults_file",
    "write_faults_file",
]
