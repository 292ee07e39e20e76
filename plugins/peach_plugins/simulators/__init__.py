"""Built-in simulators (entry-point group ``peach.simulators``)."""
