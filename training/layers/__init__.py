"""The training env's layers, each written once over SB3's VecEnv and the game batch of
`corner_env.vector_sb3.RoleVecEnv` (`vec_envs`: heading actions, the canonical frame, value
shaping, drawn games' opponents and observation), the starts the evader can win and their
curriculum (`starts`), the games drawn per episode, domain randomisation (`game_randomisation`),
and the single-env wrappers that `--vec-env subproc` and saved models' spaces use (`wrappers`)."""
