"""Sweeps and Monte Carlo campaigns of closed-loop cases on a Dask distributed engine.

- :mod:`mavobs.sweep.spec`: the sweep file (``[sweep]``, ``[base]``, ``[grid]``, ``[random]``),
  validated like every config; its expansion into cases, each with a stable ``case_id``;
- :mod:`mavobs.sweep.simcase` / :mod:`mavobs.sweep.flightcase`: one case of each kind (the
  in-process closed loop of :mod:`mavobs.simulate`; sim-vehicle + ``mavobs run`` processes in
  lock-step over UDP) and its metrics (:mod:`mavobs.sweep.casemetrics`);
- :mod:`mavobs.sweep.engine`: the Dask client (embedded LocalCluster or a scheduler address);
- :mod:`mavobs.sweep.results`: RESULTS.csv / .parquet written row by row, read back for
  ``--resume``; :mod:`mavobs.sweep.runner`: the campaign loop; :mod:`mavobs.sweep.report`:
  the table and figures of ``mavobs sweep --report``.

``mavobs sweep`` (mavobs/commands/sweep.py) is the command line; docs/sweep.md the guide.
"""
