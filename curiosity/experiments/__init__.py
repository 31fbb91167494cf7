"""Experiment tooling: the paper's studies as sweep presets, sweeps over seeds and grids (local
processes or Ray), the report of a sweep (curves with bootstrap bands, IQM tables, performance
profiles) and the results directories a clone keeps.

Sweeps:

* :mod:`curiosity.experiments.presets` -- the studies as data, and custom JSON grids;
* :mod:`curiosity.experiments.sweep` -- grid x seeds into named runs, resumable execution;
* :mod:`curiosity.experiments.naming` -- run and group names from grid values;
* :mod:`curiosity.experiments.plan` -- what to do with each run directory (new, skip, resume,
  kept, borrowed);
* :mod:`curiosity.experiments.manifest` -- a sweep directory's ``sweep.json`` and its lock;
* :mod:`curiosity.experiments.local` -- runs in fresh local processes;
* :mod:`curiosity.experiments.forkserver_init` -- the fork server's first import (it ignores a
  group SIGTERM);
* :mod:`curiosity.experiments.ray_backend` -- the same runs as Ray tasks.

Reports:

* :mod:`curiosity.experiments.records` -- a run and a group of runs, as a report reads them;
* :mod:`curiosity.experiments.reading` -- a sweep's manifest, runs and the reference rows;
* :mod:`curiosity.experiments.scoring` -- per-run scores, groups, aggregates, improvement;
* :mod:`curiosity.experiments.stats` -- IQM, stratified bootstrap intervals, profiles;
* :mod:`curiosity.experiments.mechanism` -- solving against failing runs: answer flips and the
  spheres' geometry over the last steps, a table and a figure;
* :mod:`curiosity.experiments.rendering` -- the figures and the CSV and Markdown tables;
* :mod:`curiosity.experiments.report` -- ``ane report``: puts them together;
* :mod:`curiosity.experiments.headline` -- the headline figure of the committed results.

Results and references:

* :mod:`curiosity.experiments.results` -- ``runs.csv``, ``curves.csv`` and ``study.json``;
* :mod:`curiosity.experiments.checks` -- checks of the files a report reads;
* :mod:`curiosity.experiments.paths` -- paths as committed results record them;
* :mod:`curiosity.experiments.reference` -- the random policy and the greedy planner.

The modules import each other without a cycle and through their public names
(``docs/architecture.md`` draws the direction; ``tests/test_architecture.py`` checks it).
"""
