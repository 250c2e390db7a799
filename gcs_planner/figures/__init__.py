"""Figures (matplotlib, Agg): the one home of every picture the CLI draws.

- :mod:`~gcs_planner.figures.plan`: a plan's paths, zones, terrain and convergence
  (:func:`~gcs_planner.figures.plan.save_figure` saves every figure atomically);
- :mod:`~gcs_planner.figures.sim`: a closed-loop simulation, flown against planned;
- :mod:`~gcs_planner.figures.bench`: the paper's Figures 9-12 and 14 from bench results.

Imported only by the CLI (and ``mission_io.draw``, which draws a mission file): never by the core.
"""
