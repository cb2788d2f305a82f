"""pitchlab: the thesis's aircraft pitch channel, flown on its servo bench and in a JSBSim aircraft.

The names a notebook needs are here, loaded on first use so that ``import pitchlab`` stays
cheap (no numpy, pandas or JSBSim until one is touched)::

    import pitchlab
    flight = pitchlab.fly("thesis_12p5deg_bench", controller="pi")        # a pitchlab.Flight
    result = pitchlab.compare(["thesis_12p5deg_bench"], controllers=["pi", "pid"], seeds=1,
                              out="results/my-compare")                  # a pitchlab.CampaignResult

``fly``, ``Flight`` and the rest of the flight API are :mod:`pitchlab.api`'s; ``compare`` and
``CampaignResult`` :mod:`pitchlab.campaign`'s; ``RunResult`` :mod:`pitchlab.flight.run`'s;
``controller_kind`` :mod:`pitchlab.controllers`'s; ``analyse`` and ``Analysis`` (margins, bandwidth,
handling qualities) :mod:`pitchlab.analysis.analyse`'s.
"""

from importlib.metadata import PackageNotFoundError, version as _installed_version

try:
    __version__ = _installed_version("pitchlab")
    """The installed distribution's version (``pitchlab --version``)."""
except PackageNotFoundError:  # a source tree on sys.path that was never installed
    __version__ = "0+unknown"

from pitchlab import moved as _moved

_moved.install()  # the flat layout's module names stay importable (pitchlab/moved.py)

_LAZY = {
    "fly": "pitchlab.api",
    "Flight": "pitchlab.api",
    "resolve_settings": "pitchlab.api",
    "RunResult": "pitchlab.flight.run",
    "compare": "pitchlab.campaign",
    "CampaignResult": "pitchlab.campaign",
    "controller_kind": "pitchlab.controllers",
    "load_scenario": "pitchlab.flight.scenarios",
    "plot_flight": "pitchlab.outputs.flight_report",
    "PitchlabError": "pitchlab.core.errors",
    "analyse": "pitchlab.analysis.analyse",
    "Analysis": "pitchlab.analysis.analyse",
}
"""Top-level name: the module it is loaded from on first use."""

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'pitchlab' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # once loaded, an ordinary attribute
    return value


def __dir__():
    return sorted({*globals(), *_LAZY})
