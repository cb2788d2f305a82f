"""Plants the pitch channel flies: the thesis's bench and a JSBSim aircraft, behind one interface."""

from .base import Plant, PlantSample

__all__ = ["Plant", "PlantSample"]
