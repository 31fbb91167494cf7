"""Training the VQA model (``ane train-vqa``): :mod:`~vqa.training.config` (the configuration
and its recipes, without torch), :mod:`~vqa.training.train` (a run's set-up),
:mod:`~vqa.training.loop` (its steps) and :mod:`~vqa.training.checkpoint` (the checkpoint
format).

Nothing is imported here, so the configuration stays importable without torch.
"""
