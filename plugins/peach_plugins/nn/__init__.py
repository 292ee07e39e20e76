"""Shared neural-network building blocks for the built-in plugins."""
