"""Simulated human demonstrators: bodies, task plans, the human scene, the simulated estimator."""
