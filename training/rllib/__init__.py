"""Ray RLlib: training in self-play (`self_play`) on the game as an RLlib env (`env`), and its
exported modules as players (`players`)."""
