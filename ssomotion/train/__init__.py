"""Training: the loop of both stages, the joint-hint masking, corpus opening, a synthetic corpus."""

from ssomotion.train.loop import TrainConfig, TrainResult, train

__all__ = ["TrainConfig", "TrainResult", "train"]
