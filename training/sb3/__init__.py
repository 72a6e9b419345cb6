"""Stable-baselines3 learning: the training loop (`loop`), imitation of a teacher (`imitation`) and
saved models, read without unpickling (`model_files`)."""
