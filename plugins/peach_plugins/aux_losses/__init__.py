"""Built-in auxiliary losses (entry-point group ``peach.aux_losses``)."""
