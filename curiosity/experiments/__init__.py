"""Experiment tooling: the paper's studies as sweep presets, sweeps over seeds and grids (local
processes or Ray), and the report of a sweep (curves with bootstrap bands, IQM tables).

* :mod:`curiosity.experiments.presets` -- the studies as data, and custom JSON grids;
* :mod:`curiosity.experiments.sweep` -- grid x seeds into named runs, resumable execution;
* :mod:`curiosity.experiments.ray_backend` -- the same runs as Ray tasks;
* :mod:`curiosity.experiments.stats` -- IQM and (stratified) bootstrap confidence intervals;
* :mod:`curiosity.experiments.report` -- ``ane report``: curves and summary tables.
"""
