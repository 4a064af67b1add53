"""FMPy's command line (``fmpy simulate``, ``fmpy info`` ...) with the plant imported first.

``python -m hil.fmu.run_fmpy simulate DIR/MRSuspensionPlant.fmu ...`` is ``fmpy simulate
...`` in a process that has imported the plant (``hil.sim.mil``) before FMPy loads the FMU.
With pythonfmu 0.7, a Python process in which the plant's modules are first imported by the
FMU (inside its fmi2 calls) aborts at its exit in most runs ("corrupted double-linked list",
a heap corruption found by the garbage collector), after its results are written; imported
by the process itself first, it ends cleanly (``docs/fmu.md``, "Errors").
"""

from __future__ import annotations

import sys


def main(argv=None) -> int:
    from fmpy.cli import main as fmpy_main

    import hil.sim.mil  # noqa: F401 -- imported for its side effect, see the module docstring

    sys.argv = ["fmpy", *(sys.argv[1:] if argv is None else argv)]
    return int(fmpy_main() or 0)


if __name__ == "__main__":
    sys.exit(main())
