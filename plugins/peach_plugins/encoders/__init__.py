"""Built-in context encoders (entry-point group ``peach.encoders``)."""
