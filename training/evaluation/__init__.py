"""Measuring players against the game's value: episodes and their ratios to t_f* (`evaluate`), the
score cards on the shipped suites of starts (`score_cards`, `suites/`), and figures of learned
players (`plots`)."""
