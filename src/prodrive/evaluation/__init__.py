"""Metric caching over splits, running agents, strict accounting of scenes, PDMS tables and reports."""
