"""The paper's human pipeline, the same code for real RealSense recordings and simulated ones."""
