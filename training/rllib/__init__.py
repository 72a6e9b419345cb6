"""Ray RLlib: training in self-play (`self_play`) and its exported modules as players
(`players`)."""
