"""pitchlab: the thesis's aircraft pitch channel, flown on its servo bench and in a JSBSim aircraft."""

__version__ = "0.1.0"
