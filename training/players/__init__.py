"""Players by name, scripted and learned, for one game and for many (`registry`)."""
