"""Training: datasets over the data engine's output and the four stages (VAE, latent DDM,
task-conditioned DDM, classifier) with resumable, atomic checkpoints; ``export`` ships a run."""
