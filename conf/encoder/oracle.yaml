# Oracle: the true (normalised) parameters are the latent; no learned encoder.
name: oracle
hparams: {}
