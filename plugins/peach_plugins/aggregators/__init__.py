"""Built-in context aggregators (entry-point group ``peach.aggregators``)."""
