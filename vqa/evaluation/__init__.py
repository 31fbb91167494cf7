"""Evaluating a VQA checkpoint (``ane eval-vqa``): :mod:`~vqa.evaluation.config` (its options,
without torch), :mod:`~vqa.evaluation.predict` (the model's answers),
:mod:`~vqa.evaluation.metrics` (the counting metrics),
:mod:`~vqa.evaluation.boundary` (the distances to the relation thresholds),
:mod:`~vqa.evaluation.scores` (the report's metric families, pure functions of the rows),
:mod:`~vqa.evaluation.evaluate` (the report assembled from them) and
:mod:`~vqa.evaluation.report` (its table and plot).
"""
