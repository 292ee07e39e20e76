"""Abstract interfaces that plugins implement, and what they are told about the scene."""

from peach.interfaces.aggregator import Aggregator
from peach.interfaces.aux_loss import AuxLoss
from peach.interfaces.encoder import ContextEncoder, EncoderOutput
from peach.interfaces.scene import Scene, ScenePreset
from peach.interfaces.simulator import Simulator, masked_rollout_mse
from peach.interfaces.spec import ModelSpec

__all__ = [
    "Aggregator",
    "AuxLoss",
    "ContextEncoder",
    "EncoderOutput",
    "ModelSpec",
    "Scene",
    "ScenePreset",
    "Simulator",
    "masked_rollout_mse",
]
