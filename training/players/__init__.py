"""Players by name, for one game and for many: the registry of scripted players and the specs it
takes (`registry`), what a spec names (`specs`), and learned SB3 models as players
(`model_players`)."""
