"""Headless matplotlib renders of scenes: BEV (map, agents, trajectories) and camera grids."""
