name: softmax
hparams: {}
