"""Training and evaluation: the LightningModule, evaluation loops and the run driver."""
