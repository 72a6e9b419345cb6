"""The training env's layers: heading actions, the canonical frame and value shaping
(`wrappers`, `vec_envs`), the starts the evader can win and their curriculum (`starts`), and the
games drawn per episode, domain randomisation (`game_randomisation`)."""
