"""A stock JSBSim aircraft with pitchlab's channel added at load time.

In the spirit of JSBSim's tests/JSBSim_utils.py ``FlightModel`` (which parses an aircraft file
with ElementTree, adds a ``<system>``, writes it into a sandbox and loads from there):
:func:`model_location` builds, once per process and cached on disk by a digest of the profile
and the stock files, a sandbox ``aircraft/NAME/`` holding

- symlinks to the stock folder's entries (engines, systems, the stock IC files) and to the
  profile folder's IC files;
- ``NAME.xml``, the stock model with its ``<output>`` elements removed (nothing writes files or
  opens sockets), the component that wrote the elevator summing property
  (``[attach] elevator_property``, normally ``fcs/elevator-pos-rad``) redirected to
  :data:`STOCK_ELEVATOR` (in an included system file, as J3Cub's ``Systems/Conventional
  Controls.xml``, that file is patched in the sandbox), a ``<system file="pitchlab_attach"/>``,
  and at the end of its ``<flight_control>`` the summer "stock elevator position + pitchlab's
  servo deflection, clipped to the profile's travel" writing the summing property (in the
  flight control, which JSBSim runs after the systems, so the sum sees this frame's stock
  position: the trim needs that);
- ``pitchlab_attach.xml``: pitchlab's interface nodes (as ``aircraft/c172x/pitchlab_interface.xml``),
  a wing leveler engaged by ``[attach] roll_engage_property`` after the trim, writing
  ``[attach] roll_property`` (a trim input the aileron chain sums and ``do_simple_trim`` leaves
  alone, so the leveler adds to what the trim found), and optionally an automatic mixture
  (``[attach] mixture_properties``; c172x's own: mixture = P_amb / P_std).

An aircraft with ``[model] file`` (pitchlab's own model, c172x) is loaded from its folder as is.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from pitchlab.core import jsbsim_properties as P
from pitchlab.core.errors import PitchlabError
from pitchlab.core.jsbsim_files import MAX_XML_BYTES, check_aircraft_file, parse_xml
from pitchlab.core.units import DEG
from pitchlab.plants.profiles import PROFILE_FILE, AircraftProfile

ATTACH_VERSION = "1"
"""Bumped when the generated files change: part of the sandbox digest."""
STOCK_ELEVATOR = "pitchlab/stock/elevator-pos-rad"
"""Where the stock component that wrote the elevator summing property writes instead."""
SYSTEM_FILE = "pitchlab_attach"

LEVELER_PHI_GAIN_PER_S = 2.0
"""Wing leveler: roll-rate command per rad of bank, 1/s (chosen: a 0.5 s bank time constant)."""
LEVELER_RATE_LIMIT_RAD_S = 0.174
"""Roll-rate command limit, rad/s: JSBSim systems/Autopilot.xml's guidance/roll-rate-limit."""
LEVELER_RATE_GAIN = 2.5
"""Aileron command per rad/s of roll-rate error: Autopilot.xml's ap/roll-command-pid-control kp."""
LEVELER_AUTHORITY = 0.5
"""Largest aileron command the leveler adds, normalised (chosen: half the stick)."""

_BUILT: dict = {}


def _files_digest(h, folder: Path) -> None:
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            h.update(path.relative_to(folder).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")


def profile_digest(profile: AircraftProfile) -> str:
    """SHA-256 of what the aircraft flies: the profile folder's files (profile, IC files, an own
    model), and for a stock model the stock folder's files and this module's version, with the
    property names it writes into the built model (a renamed property must rebuild it)."""
    h = hashlib.sha256(ATTACH_VERSION.encode() + Path(__file__).read_bytes() + Path(P.__file__).read_bytes())
    _files_digest(h, profile.folder)
    stock = profile.stock_dir()
    if stock is not None:
        h.update(b"stock\0" + profile.stock.encode())
        _files_digest(h, stock)
    return h.hexdigest()


def model_location(profile: AircraftProfile) -> tuple[Path, str]:
    """(JSBSim root holding ``aircraft/NAME/NAME.xml``, NAME) of the profile's model."""
    if profile.stock is None:
        return profile.folder.parent.parent, profile.name
    digest = profile_digest(profile)
    key = (profile.name, digest)
    if key not in _BUILT:
        _BUILT[key] = _sandbox(profile, digest)
    return _BUILT[key], profile.name


def _sandbox(profile: AircraftProfile, digest: str) -> Path:
    base = Path(tempfile.gettempdir()) / f"pitchlab-aircraft-{os.getuid() if hasattr(os, 'getuid') else 'u'}"
    final = base / f"{profile.name}-{digest[:20]}"
    if (final / "aircraft" / profile.name / f"{profile.name}.xml").is_file():
        return final
    base.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{profile.name}-", dir=base))
    try:
        _build(profile, work / "aircraft" / profile.name)
        try:
            os.rename(work, final)
        except OSError:  # another process built it first
            shutil.rmtree(work, ignore_errors=True)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return final


def _read(path: Path) -> ET.ElementTree:
    if path.stat().st_size > MAX_XML_BYTES:
        raise PitchlabError(f"{path}: larger than {MAX_XML_BYTES} bytes")
    try:
        return ET.parse(path)  # a file of the jsbsim wheel: its internal entities are expanded
    except ET.ParseError as exc:
        raise PitchlabError(f"{path}: malformed XML: {exc}") from None


def _redirect(element: ET.Element, prop: str) -> int:
    """Point every component of ``element`` that writes ``prop`` at :data:`STOCK_ELEVATOR`."""
    count = 0
    for el in element.iter():
        if el.tag in ("channel", "system", "flight_control", "autopilot", "property", "fdm_config"):
            continue
        if (el.get("name") or "").strip() == prop:
            el.set("name", STOCK_ELEVATOR)
            count += 1
        for out in el.findall("output"):
            if (out.text or "").strip() == prop:
                out.text = STOCK_ELEVATOR
                count += 1
    return count


def _included(stock: Path, name: str) -> Path | None:
    for candidate in (name, f"{name}.xml", f"Systems/{name}", f"Systems/{name}.xml"):
        path = stock / candidate
        if path.is_file():
            return path
    return None


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib) -> ET.Element:
    el = ET.SubElement(parent, tag, attrib)
    if text is not None:
        el.text = text
    return el


def _clip(parent: ET.Element, low: float | str, high: float | str) -> None:
    clip = _sub(parent, "clipto")
    _sub(clip, "min", f"{low}")
    _sub(clip, "max", f"{high}")


def _summer_channel(profile: AircraftProfile) -> ET.Element:
    low, high = profile.travel_deg
    channel = ET.Element("channel", name="pitchlab elevator")
    summer = _sub(channel, "summer", name="pitchlab/elevator-sum-rad")
    _sub(summer, "input", STOCK_ELEVATOR)
    _sub(summer, "input", P.SERVO_ELEVATOR_DELTA_RAD)
    _clip(summer, repr(low * DEG), repr(high * DEG))
    _sub(summer, "output", profile.elevator_property)
    return channel


def system_element(profile: AircraftProfile) -> ET.Element:
    """The generated ``<system>``: interface nodes, wing leveler, automatic mixture."""
    system = ET.Element("system", name="pitchlab attach")
    for name, default in (P.SCENARIO_PROPERTIES | {P.SERVO_ELEVATOR_DELTA_RAD: 0.0,
                                                   profile.roll_engage_property: 0.0}).items():
        _sub(system, "property", f" {name} ", value=f"{0.0 if default is None else default:g}")
    roll = _sub(system, "channel", name="pitchlab wing leveler")
    rate = _sub(roll, "pure_gain", name="pitchlab/roll/rate-cmd-rad_sec")
    _sub(rate, "input", f"-{P.PHI_RAD}")
    _sub(rate, "gain", f"{LEVELER_PHI_GAIN_PER_S:g}")
    _clip(rate, -LEVELER_RATE_LIMIT_RAD_S, LEVELER_RATE_LIMIT_RAD_S)
    error = _sub(roll, "summer", name="pitchlab/roll/rate-error-rad_sec")
    _sub(error, "input", "pitchlab/roll/rate-cmd-rad_sec")
    _sub(error, "input", f"-{P.P_AERO_RAD_S}")
    cmd = _sub(roll, "pure_gain", name="pitchlab/roll/aileron-raw-norm")
    _sub(cmd, "input", "pitchlab/roll/rate-error-rad_sec")
    _sub(cmd, "gain", f"{LEVELER_RATE_GAIN:g}")
    _clip(cmd, -LEVELER_AUTHORITY, LEVELER_AUTHORITY)
    gate = _sub(roll, "switch", name="pitchlab/roll/aileron-cmd-norm")
    _sub(gate, "default", value="0")
    _sub(gate, "test", f" {profile.roll_engage_property} ne 0 ", value="pitchlab/roll/aileron-raw-norm")
    _sub(gate, "output", profile.roll_property)
    if profile.mixture_properties:
        mix = _sub(system, "channel", name="pitchlab automatic mixture")
        for i, name in enumerate(profile.mixture_properties):
            f = _sub(mix, "fcs_function", name=f"pitchlab/mixture/cmd-norm-{i}")
            fn = _sub(f, "function")
            table = _sub(fn, "table")
            _sub(table, "independentVar", P.AMBIENT_P_PSF, lookup="row")
            _sub(table, "tableData", "\n 0 0.0\n 2116.22 1.0\n")
            _sub(f, "output", name)
    return system


def _write(tree_or_root, path: Path) -> None:
    root = tree_or_root.getroot() if isinstance(tree_or_root, ET.ElementTree) else tree_or_root
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(ET.tostring(root, encoding="utf-8", xml_declaration=True))
    parse_xml(path, "generated JSBSim file")  # well formed, no DOCTYPE: JSBSim will read it


def _mirror(src: Path, dst: Path, patched: dict) -> None:
    """Symlink ``src``'s entries into ``dst``, descending into folders that hold a patched file."""
    dst.mkdir(parents=True, exist_ok=True)
    for entry in sorted(src.iterdir()):
        target = dst / entry.name
        if entry in patched:
            continue
        if entry.is_dir() and any(entry in p.parents for p in patched):
            _mirror(entry, target, patched)
        else:
            os.symlink(entry.resolve(), target)


def _build(profile: AircraftProfile, out: Path) -> None:
    stock = profile.stock_dir()
    model_path = stock / f"{profile.stock}.xml"
    tree = _read(model_path)
    root = tree.getroot()
    if root.tag != "fdm_config":
        raise PitchlabError(f"{model_path}: root element <{root.tag}>, not <fdm_config>")
    for el in root.findall("output"):
        root.remove(el)
    patched: dict = {}
    found = _redirect(root, profile.elevator_property)
    for el in [*root.findall("system"), *root.findall("autopilot"), *root.findall("flight_control")]:
        name = el.get("file")
        if not name:
            continue
        path = _included(stock, name)
        if path is None:
            continue
        sub = _read(path)
        n = _redirect(sub.getroot(), profile.elevator_property)
        if n:
            patched[path] = sub
            found += n
    if not found:
        raise PitchlabError(f"{profile.path}: field attach.elevator_property = {profile.elevator_property!r}: no "
                            f"component of {model_path} or its aircraft-folder system files writes it")
    fcs = root.find("flight_control")
    if fcs is None:
        fcs = ET.SubElement(root, "flight_control", name="pitchlab")
    children = list(root)
    root.insert(children.index(fcs), ET.Element("system", file=SYSTEM_FILE))
    fcs.append(_summer_channel(profile))
    patched[model_path] = tree
    # the profile's IC files, then the stock entries around the patched files
    out.mkdir(parents=True, exist_ok=True)
    for path in sorted(profile.folder.glob("*.xml")):
        os.symlink(path.resolve(), out / path.name)
    for entry in sorted(stock.iterdir()):
        if (out / entry.name).exists() or entry in patched:
            continue
        if entry.is_dir() and any(entry in p.parents for p in patched):
            _mirror(entry, out / entry.name, patched)
        else:
            os.symlink(entry.resolve(), out / entry.name)
    for path, sub in patched.items():
        rel = path.relative_to(stock)
        dest = out / (f"{profile.name}.xml" if path == model_path else rel)
        _write(sub, dest)
    _write(system_element(profile), out / f"{SYSTEM_FILE}.xml")
    check_aircraft_file(out / f"{profile.name}.xml")
    (out / PROFILE_FILE).write_text(f"# built from {profile.path}\n")
