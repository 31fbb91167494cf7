"""Training the VQA model (``ane train-vqa``): :mod:`~vqa.training.config` (the configuration
and its recipes, without torch), :mod:`~vqa.training.train` (a run's set-up),
:mod:`~vqa.training.loop` (its steps), :mod:`~vqa.training.state` (where a run is),
:mod:`~vqa.training.checkpoint` (the checkpoint format) and :mod:`~vqa.training.rundir` (the
names of a run folder's files, without torch).

Nothing is imported here, so the configuration stays importable without torch.
"""
