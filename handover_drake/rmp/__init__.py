"""Riemannian Motion Policies (pure numpy): leaves, task maps, pullback and resolve."""
