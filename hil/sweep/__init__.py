"""``hil sweep``: ride evaluation at scale, one model-in-the-loop run per row of a grid or a sample.

* :mod:`hil.sweep.spec`: the sweep definition (TOML), checked, expanded into rows with stable run ids;
* :mod:`hil.sweep.runner`: one row's run and its metrics (:func:`~hil.sweep.runner.run_case`), on
  any ``concurrent.futures`` executor (a local process pool or a Dask cluster);
* :mod:`hil.sweep.table`: the finished runs kept one file per run id (the resume store) and the
  table, ``sweep.csv`` and ``sweep.parquet``;
* :mod:`hil.sweep.figures`: comfort against road holding with the Pareto fronts, carpet plots.

``docs/sweep.md`` has the file format and the command.
"""
