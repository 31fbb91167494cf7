"""Learned perception for Ask & Explore: VQA dataset generation, the CNN-LSTM model, its training
and the learned answerer. ``vqa`` may import ``curiosity``; ``curiosity`` never imports ``vqa``.
"""
