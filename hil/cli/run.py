"""``hil run``, the main job: passive MIL and semi-active HIL (plant and ECU processes over CAN).

The parser is :mod:`hil.cli.run_args`; the run is :func:`hil.pipeline.run.run`. This module
hands the one to the other and prints the result: every file written and the verdict.

Exit status: 0 for a complete and valid run; 3 (:data:`hil.pipeline.run.EXIT_INVALID`) for a
complete run whose own evidence contradicts its numbers (``summary.json``
``validity.reasons``); 1 for a run that could not complete (a node failed or was killed,
Ctrl-C, a full disk); 2 for bad arguments or input.
"""

from __future__ import annotations

import sys

from hil.pipeline.run import RunOptions, run


def _do_run(args) -> int:
    outcome = run(RunOptions.from_args(args))
    for line in outcome.lines:
        print(line)
    verdict = outcome.verdict_lines()
    print(*verdict, sep="\n", file=sys.stdout if outcome.exit_status == 0 else sys.stderr)
    return outcome.exit_status
