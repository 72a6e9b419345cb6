"""corner_env package."""
