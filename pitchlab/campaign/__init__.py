"""Controller comparison campaigns (``pitchlab compare``): many runs, their statistics, a report.

scenario(s) -> :mod:`.plan` (runs and seeds) -> :mod:`.executors` (flown by :mod:`.worker`)
-> :mod:`.store` (each run saved as it ends) -> :mod:`.tables` (metrics, statistics, ranks)
-> :mod:`.claims` and :mod:`.report` (overlays, HTML). :func:`compare` runs the chain.
"""

from pitchlab.campaign.runner import THESIS_SCENARIOS, CampaignResult, compare

__all__ = ["compare", "CampaignResult", "THESIS_SCENARIOS"]
