"""pitchlab's XML input read safely, and JSBSim's files checked before JSBSim sees them.

:func:`parse_xml` reads every XML file pitchlab takes (scenarios, aircraft, initial
conditions) with an expat parser that refuses a document type declaration (``<!DOCTYPE``)
outright, so no entity is ever declared or expanded: a "billion laughs" document is refused
at its first line whatever libexpat version Python is linked against. Files larger than
:data:`MAX_XML_BYTES` are refused unread.

JSBSim reports many faults in an initial-conditions file (a root other than
``<initialize>``, an unknown unit, a value that is not one number, format version 3) by
throwing a C++ exception its Python binding does not translate: the process aborts (exit
134) with nothing reported. :func:`check_initial_conditions` checks such a file in Python
against what JSBSim's ``FGInitialCondition::Load_v1`` reads, and :func:`check_aircraft_file`
checks an aircraft file's root (``<fdm_config>``), so a bad file is refused with one line.
"""

from __future__ import annotations

from contextlib import contextmanager
import math
import re
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.parsers import expat

from pitchlab.core.errors import PitchlabError
from pitchlab.core.units import FT, KT

MAX_XML_BYTES = 4_000_000
"""Largest XML file pitchlab reads, bytes (the aircraft file is about 15 kB)."""

_NUMBER = re.compile(r"\s*[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?\s*")
"""One number as JSBSim reads it (no 'nan', 'inf' or '1_000', which JSBSim aborts on)."""

_ANGLE = {"DEG": 1.0, "RAD": 180.0 / math.pi}
_LENGTH = {"FT": FT, "M": 1.0}
_SPEED_KTS = {"KTS": 1.0, "FT/SEC": FT / KT}  # JSBSim cannot convert M/SEC to KTS
_SPEED_FPS = {"FT/SEC": FT / KT, "KTS": 1.0, "M/SEC": 1.0 / KT}
_UNITLESS: dict = {}

IC_ELEMENTS = {
    **{name: _ANGLE for name in ("latitude", "longitude", "phi", "theta", "psi", "alpha", "beta", "gamma",
                                 "winddir")},
    **{name: _LENGTH for name in ("elevation", "altitude", "altitudeAGL", "altitudeMSL")},
    **{name: _SPEED_KTS for name in ("vc", "vt", "vground", "vwind", "hwind", "xwind")},
    **{name: _SPEED_FPS for name in ("ubody", "vbody", "wbody", "vnorth", "veast", "vdown", "roc")},
    "mach": _UNITLESS, "targetNlf": _UNITLESS, "running": _UNITLESS,
}
"""The elements of a JSBSim initial-conditions file (format 1) and the units pitchlab accepts
for each (every one JSBSim converts), with their factors to deg, m or kt; the first is the
unit JSBSim takes when none is given."""

IC_RANGES = {
    "altitude": (0.0, 20000.0, "m"), "altitudeAGL": (0.0, 20000.0, "m"), "altitudeMSL": (0.0, 20000.0, "m"),
    "elevation": (-500.0, 9000.0, "m"), "vc": (40.0, 200.0, "kt"), "vt": (40.0, 250.0, "kt"),
    "phi": (-80.0, 80.0, "deg"), "theta": (-80.0, 80.0, "deg"), "gamma": (-30.0, 30.0, "deg"),
    "mach": (0.05, 0.4, ""), "latitude": (-90.0, 90.0, "deg"),
}
"""Initial conditions a pitch-hold can start from (in deg, m or kt): the sweeps' altitude and
airspeed ranges (:data:`pitchlab.flight.sweeps.PARAMETERS`; the c172x stalls near 48 KCAS), the
envelope monitor's 80 deg attitude limit. Outside them the aircraft cannot be trimmed, and the
failure would surface as a Ziegler-Nichols search that finds no gain."""


class _Doctype(Exception):
    pass


def _refuse_doctype(*_args) -> None:
    raise _Doctype


def parse_xml(path: Path, what: str = "XML file") -> ET.Element:
    """The root element of the XML file at ``path``; PitchlabError (naming the file) if it cannot
    be read, is too large, is malformed or declares a document type (entities)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_XML_BYTES:
            raise PitchlabError(f"{path}: {what} of {size} bytes; at most {MAX_XML_BYTES} allowed")
        data = path.read_bytes()
    except OSError as exc:
        raise PitchlabError(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    builder = ET.TreeBuilder()
    parser = expat.ParserCreate()
    parser.buffer_text = True
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    parser.StartDoctypeDeclHandler = _refuse_doctype
    parser.EntityDeclHandler = _refuse_doctype
    parser.StartElementHandler = builder.start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(data, True)
    except _Doctype:
        raise PitchlabError(f"{path}: a document type declaration (<!DOCTYPE ...>) is not allowed "
                            f"in a {what} (it could declare entities)") from None
    except expat.ExpatError as exc:
        raise PitchlabError(f"{path}: malformed XML: {expat.ErrorString(exc.code)}: "
                            f"line {exc.lineno}, column {exc.offset}") from None
    return builder.close()


def check_aircraft_file(path: Path) -> None:
    """Refuse an aircraft file JSBSim would not read as one (root other than ``<fdm_config>``)."""
    root = parse_xml(path, "JSBSim aircraft file")
    if root.tag != "fdm_config":
        raise PitchlabError(f"{path}: root element <{root.tag}>; a JSBSim aircraft file is an <fdm_config>")


def _value(el: ET.Element, path: Path) -> float:
    text = el.text or ""
    if not _NUMBER.fullmatch(text):
        raise PitchlabError(f"{path}: <{el.tag}> = {text.strip()!r} is not a number")
    value = float(text)
    if not math.isfinite(value):
        raise PitchlabError(f"{path}: <{el.tag}> = {text.strip()} is not finite")
    return value


def check_initial_conditions(path: Path) -> float:
    """Check a JSBSim initial-conditions file as JSBSim's format 1 reads it; return its altitude
    above sea level, m. PitchlabError names the file and element at fault.

    The file's root is ``<initialize>`` (format 1: no ``version``, or 1.x); each child is one of
    :data:`IC_ELEMENTS`, once (``<running>`` may repeat), holding one finite number, with a unit
    pitchlab accepts for it and a value in :data:`IC_RANGES`; an altitude
    (``altitude``, ``altitudeAGL`` or ``altitudeMSL``) is given.
    """
    root = parse_xml(path, "initial-conditions file")
    if root.tag != "initialize":
        raise PitchlabError(f"{path}: root element <{root.tag}>; an initial-conditions file is a JSBSim "
                            "<initialize>")
    version = root.get("version")
    if version is not None:
        if not _NUMBER.fullmatch(version):
            raise PitchlabError(f"{path}: <initialize version={version!r}> is not a number")
        if not 1.0 <= float(version) < 2.0:
            raise PitchlabError(f"{path}: <initialize version={version!r}>; pitchlab reads format 1 "
                                "(no version, or 1.x)")
    values: dict[str, float] = {}
    for el in root:
        if el.tag not in IC_ELEMENTS:
            raise PitchlabError(f"{path}: element <{el.tag}> not known to JSBSim's initial conditions; "
                                f"allowed: {', '.join(IC_ELEMENTS)}")
        if el.tag in values and el.tag != "running":
            raise PitchlabError(f"{path}: <{el.tag}> is given twice")
        units = IC_ELEMENTS[el.tag]
        extra = sorted(set(el.attrib) - ({"unit"} if units else set()))
        if extra:
            raise PitchlabError(f"{path}: <{el.tag}> attribute {extra[0]!r} not supported"
                                + ("; allowed: unit" if units else ""))
        value = _value(el, path)
        if units:
            unit = el.get("unit", next(iter(units)))
            if unit not in units:
                raise PitchlabError(f"{path}: <{el.tag}> unit {unit!r}; allowed: {', '.join(units)}")
            value *= units[unit]
        elif el.tag == "running" and value != int(value):
            raise PitchlabError(f"{path}: <running> = {value:g} must be an engine index (-1: all)")
        low, high, unit_name = IC_RANGES.get(el.tag, (-math.inf, math.inf, ""))
        if not low <= value <= high:
            raise PitchlabError(f"{path}: <{el.tag}> = {value:g} {unit_name} is outside "
                                f"[{low:g}, {high:g}] {unit_name}")
        values[el.tag] = value
    agl = values.get("altitude", values.get("altitudeAGL"))
    if agl is not None:  # JSBSim's order: altitude (above ground), altitudeAGL, altitudeMSL
        return values.get("elevation", 0.0) + agl
    if "altitudeMSL" in values:
        return values["altitudeMSL"]
    raise PitchlabError(f"{path}: no altitude; give <altitude>, <altitudeAGL> or <altitudeMSL>")


@contextmanager
def flightgear_directive(address: str, port: int, rate_hz: float):
    """A JSBSim output-directives file (a temporary file, removed on exit) that streams the
    FlightGear native-FDM packet (JSBSim's ``FGOutputFG``, net_fdm version 24) over UDP to
    ``address`` (a numeric IPv4 address: nothing in it is read as XML) and ``port``, ``rate_hz``
    times a second."""
    if not re.fullmatch(r"[0-9]{1,3}(\.[0-9]{1,3}){3}", address) or not 0 < int(port) < 65536:
        raise PitchlabError(f"FlightGear output {address}:{port}: need a numeric IPv4 address and a port 1-65535")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise PitchlabError(f"FlightGear output rate {rate_hz!r} Hz: need a positive number")
    text = (f'<?xml version="1.0"?>\n<output name="{address}" type="FLIGHTGEAR" port="{int(port)}" '
            f'protocol="UDP" rate="{float(rate_hz)!r}"/>\n')
    with tempfile.TemporaryDirectory(prefix="pitchlab-fg-") as folder:
        path = Path(folder) / "flightgear_output.xml"
        path.write_text(text, encoding="utf-8")
        yield path
