"""Scoring policies: the evaluator, the leaderboard, the deployment protocol, the collection effort."""
