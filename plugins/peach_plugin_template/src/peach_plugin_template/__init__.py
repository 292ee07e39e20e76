"""A template peach plugin package."""
