"""Vectorised NAVSIM v1.1 PDM score: simulation (LQR + kinematic bicycle), sub-metrics and aggregation.

The public surface is :func:`score_proposals` (batches of proposals against batches of scenes),
:func:`pdm_score` (one trajectory, one scene) and their config and result types.
"""

from prodrive.scoring.config import PDMScorerConfig as PDMScorerConfig
from prodrive.scoring.config import ScoringMode as ScoringMode
from prodrive.scoring.scene import SceneBatch as SceneBatch
from prodrive.scoring.scene import ScoringScene as ScoringScene
from prodrive.scoring.score import PDMSubscores as PDMSubscores
from prodrive.scoring.score import pdm_score as pdm_score
from prodrive.scoring.score import score_proposals as score_proposals
