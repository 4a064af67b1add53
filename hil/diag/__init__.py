"""The tester's side of the ECU's diagnostics: DTC texts, the UDS client on the project's bus
(udsoncan over can-isotp) and ``hil diag``'s steps. The ECU's side is ``firmware_py/diag.py``."""
