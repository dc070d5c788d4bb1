"""Sweeps: render a grid (or a random sample) of bounce-stroke parameters in parallel
(``drumc sweep``; docs/sweep.md).

    load_grid → points → run_sweep (batched tasks, joblib) → DIR/results.csv + files
    (grid.py)   (grid.py)  (run.py)
"""
