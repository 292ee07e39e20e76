name: mean
hparams: {}
