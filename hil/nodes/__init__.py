"""The processes on the bus and one HIL run of them.

:mod:`hil.nodes.plant_node` (``hil-plant``) puts ``plant`` on a bus,
:mod:`hil.nodes.ecu_node` (``hil-ecu``) is the firmware's host port (its 1 ms task on a
bus), and :mod:`hil.nodes.run` starts both with the candump logger for one scenario
(:mod:`hil.nodes.launch`: processes and CPU placement; :mod:`hil.nodes.outage`: standing
in for a killed ECU).

May import: :mod:`hil.faults`, :mod:`hil.logs`, :mod:`hil.twin` (the firmware the ECU node
steps), :mod:`hil.bus`, ``plant``, ``firmware_py``.
Not :mod:`hil.sim` (its sibling) nor anything above.
"""
