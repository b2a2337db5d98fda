"""Simulations: the actual games and the simplified training sims built from them."""
