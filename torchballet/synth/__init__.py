"""Synthesis of new motion and video by random walks on the learned transitions."""

from torchballet.synth.walk import SynthesizedVideo, random_walk, synthesize_video

__all__ = ["SynthesizedVideo", "random_walk", "synthesize_video"]
