"""The sweep's results on disk: one file per finished run (the resume store) and the table, CSV and Parquet.

``DIR/runs/<run id>.json`` holds one run's parameters and result columns, written whole
(:func:`hil.files.write_atomic`) as soon as the run finishes, so a sweep killed at any moment
keeps every run it finished. Floats are written as JSON numbers by Python's shortest
round-trip ``repr``, so a result read back is the same float, bit for bit.

``DIR/sweep.csv`` and ``DIR/sweep.parquet`` have one row per sweep row, in row order, the
parameter columns then the result columns (:data:`hil.sweep.runner.RESULT_COLUMNS`). A value
that does not apply (``road_seed`` of a bump test, a gain of another controller, the metrics
of a run that is not valid, the time on the stops of a model without stops) is empty in the
CSV and null in the Parquet file; no column holds NaN. Floats in the CSV are ``repr``, the
shortest text that reads back to the same float.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from hil.files import write_atomic, write_bytes_atomic
from hil.sweep.runner import RESULT_COLUMNS
from hil.sweep.spec import INTEGER_AXES, TEXT_AXES, Case, Sweep

RUNS_DIR = "runs"
CSV_NAME = "sweep.csv"
PARQUET_NAME = "sweep.parquet"
#: ``n_substeps`` is text: a whole number of RK4 sub-steps or ``fast`` (the adaptive setting).
_TEXT_COLUMNS = {"run_id", *TEXT_AXES, "status", "reason", "n_substeps"}
_INTEGER_COLUMNS = {"index", *INTEGER_AXES}
_ARROW_TYPES = {"text": pa.string(), "integer": pa.int64(), "float": pa.float64(), "bool": pa.bool_()}


def column_kind(column: str) -> str:
    """``text``, ``integer``, ``float`` or ``bool``: the type of a table column."""
    if column in _TEXT_COLUMNS:
        return "text"
    if column in _INTEGER_COLUMNS:
        return "integer"
    if column == "valid":
        return "bool"
    return "float"


class RunStore:
    """``DIR/runs/<run id>.json``: the finished runs, by run id, each with the ``engine`` that made it
    (:func:`hil.sweep.runner.fingerprint`): a run made by other code or libraries is not reused."""

    def __init__(self, out_dir: Path, engine: dict) -> None:
        self.path = Path(out_dir) / RUNS_DIR
        self.engine = engine
        self.saved = 0
        """Runs saved by this store (this command's finished runs)."""

    def _file(self, run_id: str) -> Path:
        return self.path / f"{run_id}.json"

    def load(self, cases) -> dict[str, dict]:
        """The results already finished for these cases, by run id (a file whose parameters or
        engine differ, or that does not parse, does not count: that run is done again)."""
        done = {}
        for case in cases:
            if case.run_id in done:
                continue
            try:
                data = json.loads(self._file(case.run_id).read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            result = data.get("result") if isinstance(data, dict) else None
            if (
                data.get("params") == case.params
                and data.get("engine") == self.engine
                and isinstance(result, dict)
                and set(result) == set(RESULT_COLUMNS)
            ):
                done[case.run_id] = result
        return done

    def save(self, case: Case, result: dict) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        text = json.dumps(
            {"run_id": case.run_id, "params": case.params, "result": result, "engine": self.engine},
            indent=1,
            allow_nan=False,
        )
        write_atomic(self._file(case.run_id), text + "\n")
        self.saved += 1


def table_columns(sweep: Sweep) -> tuple[str, ...]:
    return (*sweep.columns, *RESULT_COLUMNS)


def table_rows(sweep: Sweep, results: dict[str, dict]) -> list[dict]:
    """Every row in row order: ``index``, ``run_id``, the parameters, the result columns."""
    rows = []
    for case in sweep.cases:
        rows.append({"index": case.index, "run_id": case.run_id, **case.params, **results[case.run_id]})
    return rows


def _csv_cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def csv_text(columns, rows) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_csv_cell(row[c]) for c in columns])
    return buf.getvalue()


def _arrow_values(column: str, rows) -> list:
    values = [row[column] for row in rows]
    if column_kind(column) == "text":
        return [None if v is None else str(v) for v in values]
    return values


def arrow_table(columns, rows) -> pa.Table:
    arrays = {c: pa.array(_arrow_values(c, rows), type=_ARROW_TYPES[column_kind(c)]) for c in columns}
    return pa.table(arrays)


def write_table(out_dir: Path, sweep: Sweep, results: dict[str, dict]) -> list[dict]:
    """Write ``sweep.csv`` and ``sweep.parquet`` (each whole); return the rows."""
    columns = table_columns(sweep)
    rows = table_rows(sweep, results)
    write_atomic(Path(out_dir) / CSV_NAME, csv_text(columns, rows))
    sink = pa.BufferOutputStream()
    pq.write_table(arrow_table(columns, rows), sink)
    write_bytes_atomic(Path(out_dir) / PARQUET_NAME, sink.getvalue().to_pybytes())
    return rows
