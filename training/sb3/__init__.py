"""Stable-baselines3 learning: the algorithms and their hyperparameter presets (`algorithms`),
saved models read without unpickling (`model_files`), imitation of a teacher (`imitation`) and
the training loop (`loop`)."""
