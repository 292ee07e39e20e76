"""The Oracle encoder: the latent of every context is the task's true parameter vector."""

from __future__ import annotations

from peach.data.batch import TaskBatch
from peach.errors import ConfigError, DataError
from peach.interfaces.encoder import ContextEncoder, EncoderOutput
from peach.interfaces.spec import ModelSpec


class OracleEncoder(ContextEncoder):
    """No learned encoder: ``latents[b, c] = batch.params[b]`` for every context ``c``.

    ``latent_dim`` is ``spec.n_params``; the module has no parameters.  With the mean (or
    max, or softmax) aggregator the task latent is then exactly the normalised parameter
    vector, which the simulator broadcasts to every node at every step: the paper's Oracle.
    Padded contexts get the parameters too (they are the task's, whatever the context); the
    aggregators ignore them.
    """

    consumes = "params"

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        if spec.n_params <= 0:
            raise ConfigError("the oracle encoder needs spec.n_params > 0")
        self.latent_dim = spec.n_params

    def forward(self, batch: TaskBatch) -> EncoderOutput:
        params = batch.params
        b, c = batch.context.mask.shape
        if params.shape != (b, self.latent_dim):
            raise DataError(
                f"params must be [B, {self.latent_dim}] = [{b}, {self.latent_dim}], "
                f"got {tuple(params.shape)}"
            )
        return EncoderOutput(latents=params[:, None, :].expand(b, c, self.latent_dim))
