"""Comparisons with Stable-Baselines3 on the same env, budget and run folder (top layer)."""
