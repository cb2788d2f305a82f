"""The one registry of gyro presets, shared by the channel and the MEMS tools.

A preset is a name (``thesis``, ``datasheet``, ``ideal``) with two faces: its physical parameter
set (:func:`pitchlab.gyro.mems.presets.physical_params`, solved from the figures it must reproduce),
which the loop flies (:meth:`GyroPreset.make`, what :func:`pitchlab.gyro.presets.make_gyro` returns), and
its behavioural reference (:class:`pitchlab.gyro.model.GyroParams`), the compact stand-in with the same
targets. Settings, the CLI and the MEMS tools all take their names from :data:`GYRO_PRESETS`.
"""

from __future__ import annotations

from dataclasses import dataclass

from pitchlab.gyro.mems.presets import PRESET_NAMES, make_physical_gyro, physical_params
from pitchlab.gyro.model import BEHAVIOURAL, GyroParams


@dataclass(frozen=True)
class GyroPreset:
    """A named gyro: its summary and where each of its models comes from."""

    name: str
    summary: str

    def physical(self):
        """The physical parameter set (:class:`pitchlab.gyro.mems.device.PhysicalParams`)."""
        return physical_params(self.name)

    def behavioural(self):
        """The behavioural reference's parameters (:class:`pitchlab.gyro.model.GyroParams`)."""
        return BEHAVIOURAL[self.name]

    def make(self, seed: int = 0):
        """The in-loop gyro (the reduced physical model of the preset's design)."""
        return make_physical_gyro(self.name, seed=seed)


GYRO_PRESETS: dict[str, GyroPreset] = {p.name: p for p in (
    GyroPreset("thesis", "Chapter 3's fault severity (air package, the thesis's temperature and noise figures)"),
    GyroPreset("datasheet", "Table 2.1's data-sheet figures (bias, repeatability, noise floor, 1086 ppm/K)"),
    GyroPreset("ideal", "no temperature sensitivity, quadrature, bias or noise: the sense and read-out dynamics only"),
)}
"""Preset name -> :class:`GyroPreset`, in the order the CLI lists them."""
if set(GYRO_PRESETS) != set(PRESET_NAMES) or set(GYRO_PRESETS) != set(BEHAVIOURAL):
    raise ImportError("gyro presets: the registry, the physical solvers and the behavioural table name "
                      "different presets")


def gyro_preset(name: str) -> GyroPreset:
    """The preset called ``name``; KeyError lists the known ones."""
    try:
        return GYRO_PRESETS[name]
    except KeyError:
        raise KeyError(f"unknown gyro preset {name!r}; known: {', '.join(GYRO_PRESETS)}") from None


def preset(name: str) -> GyroParams:
    """The behavioural parameters of the preset called ``name``; KeyError lists the known ones."""
    return gyro_preset(name).behavioural()


def make_gyro(preset_name: str, seed: int = 0):
    """The in-loop gyro of a preset: the one place the run loop gets its gyro from.

    Since the physical model (:mod:`pitchlab.gyro.mems`) this is the reduced 3-DoF model of the
    preset's design; :class:`MemsGyro` stays as the behavioural reference.
    """
    return gyro_preset(preset_name).make(seed)
