# No Context: the simulator gets no material code.
name: none
hparams: {}
