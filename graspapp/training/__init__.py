"""Training: datasets over the data engine's output (the training loops are to come)."""
