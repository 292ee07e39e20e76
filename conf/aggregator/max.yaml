name: max
hparams: {}
