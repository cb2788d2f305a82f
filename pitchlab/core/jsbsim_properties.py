"""Every JSBSim property name pitchlab reads or writes, in one place.

The ``pitchlab/...`` nodes are declared by ``aircraft/c172x/pitchlab_interface.xml`` (and, for a
stock aircraft, by the system file :mod:`pitchlab.plants.attach` generates); the rest are
JSBSim's own. Names an aircraft profile gives (its summing point, roll channel, trim controls)
are data, in ``aircraft/NAME/pitchlab.toml``. Units are JSBSim's (ft, kt, deg R, psf); plants convert to SI.
"""

# -- pitchlab's interface nodes -------------------------------------------------------------
SERVO_ELEVATOR_DELTA_RAD = "pitchlab/servo/elevator-delta-rad"
"""Written: servo deflection about the trim deflection, rad, JSBSim sign (positive nose down)."""
CMD_THETA_DEG = "pitchlab/cmd/theta-deg"
"""Scenario: pitch attitude command, deg."""
FAULT_TEMPERATURE_ON = "pitchlab/fault/temperature-on"
"""Scenario: 1 puts the gyro at the ambient temperature (plus the offset), 0 at its calibration temperature."""
FAULT_TEMPERATURE_OFFSET_K = "pitchlab/fault/temperature-offset-K"
"""Scenario: added to the ambient temperature while the temperature fault is on, K."""
FAULT_NOISE_ON = "pitchlab/fault/noise-on"
"""Scenario: 1 switches the gyro noise on."""
FAULT_NOISE_SCALE = "pitchlab/fault/noise-scale"
"""Scenario: multiplies every gyro noise amplitude (1: the preset's severity)."""

SCENARIO_PROPERTIES = {
    CMD_THETA_DEG: None,  # default: the trim attitude, set at engagement
    FAULT_TEMPERATURE_ON: 0.0,
    FAULT_TEMPERATURE_OFFSET_K: 0.0,
    FAULT_NOISE_ON: 0.0,
    FAULT_NOISE_SCALE: 1.0,
}
"""The nodes a scenario drives, with their values before any event."""

SCENARIO_PROPERTY_RANGES = {
    CMD_THETA_DEG: (-80.0, 80.0, "deg"),  # the envelope's attitude limit (pitchlab.plants.envelope)
    FAULT_TEMPERATURE_ON: (0.0, 1.0, ""),
    FAULT_TEMPERATURE_OFFSET_K: (-100.0, 100.0, "K"),  # keeps the gyro within about 170-400 K
    FAULT_NOISE_ON: (0.0, 1.0, ""),
    FAULT_NOISE_SCALE: (0.0, 100.0, ""),  # as the noise_scale sweep parameter (pitchlab.flight.sweeps)
}
"""Allowed values of the nodes a scenario drives, (lowest, highest, unit); a relative command
counts from a level trim."""

UNDRIVABLE_PREFIXES = ("simulation/", "ic/")
"""Properties a scenario must not set: JSBSim's executive (``simulation/``: its trim, reset,
linearisation, pause, output and integrator triggers; a trim or reset set from a script throws a
C++ exception that aborts the process) and the initial conditions (``ic/``, read only at a reset;
a sweep moves them, :mod:`pitchlab.flight.sweeps`). pitchlab trims once, at engagement."""
UNDRIVABLE_EXAMPLES = ("simulation/do_simple_trim", "simulation/reset", "simulation/do_linearization")
"""Named in the refusal."""

PROPERTY_NAME_PATTERN = r"[A-Za-z_][A-Za-z0-9_.-]*(\[[0-9]+\])?(/[A-Za-z_][A-Za-z0-9_.-]*(\[[0-9]+\])?)*"
"""A relative JSBSim property path: JSBSim (SimGear) throws, and aborts the process, on a path
component that does not start with a letter or '_', or holds other characters."""


def undrivable(name: str) -> bool:
    """True for a property a scenario must not set (:data:`UNDRIVABLE_PREFIXES`)."""
    return name.startswith(UNDRIVABLE_PREFIXES)

# -- JSBSim's own -------------------------------------------------------------------------
SIM_TIME_S = "simulation/sim-time-sec"
OUTPUT_RATE_HZ = "simulation/output/log_rate_hz"
"""The first output's rate (the FlightGear stream's: pitchlab's models have no other); writing it
recomputes the frames between packets from the current dt."""
RANDOM_SEED = "simulation/randomseed"
"""JSBSim's random generator (turbulence); set from the run's seed at every engagement."""
IC_ALTITUDE_FT = "ic/h-sl-ft"
IC_CAS_KTS = "ic/vc-kts"
TURBULENCE_TYPE = "atmosphere/turb-type"
"""0 none, 3 MIL-F-8785C (Milspec), 4 Tustin (JSBSim's FGWinds)."""
TURBULENCE_SEVERITY = "atmosphere/turbulence/milspec/severity"
"""Milspec/Tustin probability-of-exceedance index, 0-7 (3: moderate, 1e-3)."""
TURBULENCE_WIND_20FT_FPS = "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"
DO_SIMPLE_TRIM = "simulation/do_simple_trim"
SET_RUNNING = "propulsion/set-running"
ROLL_AUTOPILOT_ON = "ap/autopilot-roll-on"
"""c172x's wing leveler switch (JSBSim's systems/Autopilot.xml); profiles name their own."""
P_AERO_RAD_S = "velocities/p-aero-rad_sec"
AMBIENT_P_PSF = "atmosphere/P-psf"
THETA_RAD = "attitude/theta-rad"
PHI_RAD = "attitude/phi-rad"
Q_RAD_S = "velocities/q-rad_sec"
ALPHA_RAD = "aero/alpha-rad"
QBAR_PSF = "aero/qbar-psf"
VC_KTS = "velocities/vc-kts"
H_SL_FT = "position/h-sl-ft"
H_AGL_FT = "position/h-agl-ft"
NZ_G = "accelerations/Nz"
AMBIENT_T_R = "atmosphere/T-R"
ELEVATOR_POS_RAD = "fcs/elevator-pos-rad"
PITCH_TRIM_CMD_NORM = "fcs/pitch-trim-cmd-norm"
THROTTLE_CMD_NORM = "fcs/throttle-cmd-norm"
ELEVATOR_CMD_NORM = "fcs/elevator-cmd-norm"
"""The pilot's elevator command, -1..1: FGLinearization's input ``DeCmd``."""
INTEGRATOR_PROPERTIES = {
    "rotational_rate": "simulation/integrator/rate/rotational",
    "translational_rate": "simulation/integrator/rate/translational",
    "rotational_position": "simulation/integrator/position/rotational",
    "translational_position": "simulation/integrator/position/translational",
}
"""JSBSim's integrator choice for each group of states (FGPropagate's eIntegrateType: 0 none,
1 rectangular Euler, 2 trapezoidal, 3-5 Adams-Bashforth 2-4)."""
TRIMMED_CONTROLS = ("fcs/elevator-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm",
                    "fcs/pitch-trim-cmd-norm", "fcs/roll-trim-cmd-norm", "fcs/yaw-trim-cmd-norm",
                    "fcs/throttle-cmd-norm")
"""Controls zeroed before each trim, so a reused model trims exactly as a fresh one."""
TRIM_ELEVATOR_RAD = "fcs/elevator-control"
"""The trim path's deflection, before pitchlab's servo is added."""

# -- read and driven by the ArduPilot JSON backend (pitchlab.flight.sitl) ----------------------
P_RAD_S = "velocities/p-rad_sec"
R_RAD_S = "velocities/r-rad_sec"
PSI_RAD = "attitude/psi-rad"
LATITUDE_RAD = "position/lat-geod-rad"
LONGITUDE_RAD = "position/long-gc-rad"
V_NORTH_FPS = "velocities/v-north-fps"
V_EAST_FPS = "velocities/v-east-fps"
V_DOWN_FPS = "velocities/v-down-fps"
VTRUE_FPS = "velocities/vt-fps"
PILOT_ACCEL_FPS2 = ("accelerations/a-pilot-x-ft_sec2", "accelerations/a-pilot-y-ft_sec2",
                    "accelerations/a-pilot-z-ft_sec2")
"""Specific force at the pilot, body axes, ft/s^2 (about (0, 0, -32.2) in level flight)."""
SITL_SERVO_CONTROL = "elevator"
"""The channel-map control that drives the thesis's servo (servo amplifier and DC servo)."""
SITL_DIRECT_CONTROLS = {
    "aileron": ("fcs/aileron-cmd-norm", -1.0, 1.0),
    "rudder": ("fcs/rudder-cmd-norm", -1.0, 1.0),
    "throttle": ("fcs/throttle-cmd-norm", 0.0, 1.0),
}
"""Channel-map controls written straight to JSBSim: (property, value at the low PWM end, at the high)."""
