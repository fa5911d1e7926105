"""Synthetic NAVSIM-format driving world: road networks, traffic with anticipatable events, an expert ego, sensors."""
