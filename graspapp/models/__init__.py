"""Torch modules only (point encoder, FiLM ResNet1D, ...); nothing else in the pipeline
imports torch outside this package."""
