"""VQA datasets: generation from environment episodes, the HDF5 layout, reading them back.

See ``docs/dataset.md``.
"""
