"""Built-in peach plugins (scenes, encoders, simulators, ...), registered via entry points."""
