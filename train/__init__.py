"""Training of learned corrections on top of the thesis controller (``flapmav train``)."""

from train.run import TrainConfig, train

__all__ = ["TrainConfig", "train"]
