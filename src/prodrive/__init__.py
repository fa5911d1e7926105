"""ProDrive: a proactive planner, an exact NAVSIM-v1.1 PDM scorer and a synthetic NAVSIM world."""

__version__ = "0.1.0"
