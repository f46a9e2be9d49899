"""A JSBSim flight as the vehicle of a motion-cueing chain: the pilot station's motion in
REP-103 body axes and SI units, stepped by the caller.

JSBSim (``pip install jsbsim``, the optional extra ``flight``: ``pip install '.[flight]'``)
is the open flight dynamics model of FlightGear; its wheel ships about 60 aircraft and their
scripts.  :class:`Flight` loads an aircraft and a script (shipped ones by name, or a user's
files), steps it one ``dt`` at a time (:meth:`Flight.step`; the caller paces it: the core
never reads the clock), and reads what a cueing algorithm takes:

* specific force at the pilot station, gravity included: JSBSim's
  ``accelerations/a-pilot-{x,y,z}-ft_sec2`` (body FRD, ft/s^2; -32.2 on z in level flight)
  -> FLU m/s^2 ``(x, -y, -z) * 0.3048`` (+9.81 on z at rest);
* body rates relative to the earth ``velocities/{p,q,r}-rad_sec`` (FRD) -> FLU ``(p, -q, -r)``
  (the earth's own 7.3e-5 rad/s is left out, as a cabin at rest reads none either);
* attitude ``attitude/{phi,theta,psi}-rad`` (FRD in local NED) -> the FLU body in local ENU,
  REP-103 roll, pitch, yaw ``(phi, -theta, pi/2 - psi)`` as a quaternion ``x, y, z, w``.

The conversions are :mod:`stewart_emulator.core.frames`' (``frd_to_flu_scalar``,
``ned_frd_euler_to_rep103``); :data:`FLIGHT_DATA` names the flight's own figures (altitude,
speeds, angles, controls) in SI.  Nothing of JSBSim leaves this module but numbers.
"""

from __future__ import annotations

import math
import re
import tempfile
import threading
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from stewart_emulator.core.frames import (
    FT_TO_M, KNOT_TO_M_S, euler_to_quat_scalar, frd_to_flu_scalar, ned_frd_euler_to_rep103)
from stewart_emulator.errors import ConfigError, StewartError

#: The pip extra that installs JSBSim.
EXTRA = "flight"
#: Shipped scripts worth naming: a take-off, a steady turn, a rudder kick with aileron.
EXAMPLE_SCRIPTS = ("c1723", "737_cruise_steady_turn", "rudder_kick")


class FlightError(StewartError, RuntimeError):
    """JSBSim is missing, or refused to load or run a flight."""


@dataclass(frozen=True)
class FlightConfig:
    """What to fly.

    Attributes
    ----------
    script : a shipped script's name (``c1723`` or ``c1723.xml``, in JSBSim's ``scripts/``)
        or the path of a script file; ``""``: no script (``aircraft`` from ``initialize``).
    aircraft : the aircraft to fly instead of the script's: a shipped name (``c172p``) or
        the directory of a user's aircraft (``.../NAME`` holding ``NAME.xml``); ``""``: the
        script's.
    initialize : initial conditions (a reset file's name in the aircraft's directory,
        e.g. ``reset01``) instead of the script's; needed without a script.
    rate_hz : the flight model's step rate (Hz); 0: the script's own ``dt`` (120 Hz for
        most shipped ones).
    start_s : model time (s) stepped at load, before the flight starts (a script's trim,
        a take-off roll): what is published begins there.
    duration_s : the flight's length from ``start_s`` (s); 0: to the script's end.
    root_dir : a JSBSim data root (``aircraft/``, ``engine/``, ``systems/``, ``scripts/``);
        ``""``: the one the jsbsim wheel ships.
    properties : JSBSim properties set once the flight is initialised, before ``start_s``
        is stepped, as ``(name, value)`` pairs in JSBSim's own units: the weather of the
        flight (``atmosphere/turb-type`` 3 and ``atmosphere/turbulence/milspec/severity``
        for MIL-F-8785C turbulence, a wind) or a control.  A script's events may set them
        again later.  Each must exist in the loaded aircraft (ConfigError naming it).
    """

    script: str = "c1723"
    aircraft: str = ""
    initialize: str = ""
    rate_hz: float = 0.0
    start_s: float = 0.0
    duration_s: float = 0.0
    root_dir: str = ""
    properties: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "properties", parse_properties(self.properties))
        for name in ("rate_hz", "start_s", "duration_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v >= 0):
                raise ConfigError(f"flight {name} must be a number >= 0, got {v!r}")
        if self.rate_hz and not 1.0 <= self.rate_hz <= 10000.0:
            raise ConfigError(f"flight rate_hz must be 0 (the script's) or 1..10000, got "
                              f"{self.rate_hz}")
        if not self.script and not (self.aircraft and self.initialize):
            raise ConfigError("a flight needs a script, or an aircraft and its initialize "
                              "file")
        if not self.script and not self.duration_s:
            raise ConfigError("a flight without a script needs duration_s")

    def describe(self) -> str:
        what = Path(self.script).stem if self.script else "no script"
        extra = [f"aircraft {self.aircraft}"] if self.aircraft else []
        extra += [f"from {self.start_s:g} s"] if self.start_s else []
        extra += [f"{self.duration_s:g} s"] if self.duration_s else []
        extra += [f"{k}={v:g}" for k, v in self.properties]
        return f"JSBSim {what}" + (f" ({', '.join(extra)})" if extra else "")

    def properties_text(self) -> str:
        """:attr:`properties` as one string ``"name=value, ..."`` (the node's parameter)."""
        return ", ".join(f"{k}={v!r}" for k, v in self.properties)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["properties"] = dict(self.properties)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "flight") -> "FlightConfig":
        """From a scenario's ``flight:`` mapping; raises ConfigError naming an unknown key."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: 'flight' must be a mapping")
        known = {f for f in cls.__dataclass_fields__}
        bad = sorted(set(data) - known)
        if bad:
            raise ConfigError(f"{source}: unknown flight key {bad[0]!r} (keys: "
                              f"{', '.join(sorted(known))})")
        kw = {k: (str(v) if isinstance(getattr(cls, k, ""), str) else v)
              for k, v in data.items()}
        try:
            return cls(**kw)
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None


def parse_properties(spec: Any) -> tuple[tuple[str, float], ...]:
    """JSBSim property settings as ``(name, value)`` pairs, from a mapping ``{name: value}``,
    pairs, strings ``"name=value"`` or one string ``"name=value, name=value"`` (a ROS
    parameter's form); ConfigError for anything else, a name given twice or a value that is
    not a finite number."""
    if spec is None or spec == "" or spec == ():
        return ()
    if isinstance(spec, str):
        spec = [part for part in re.split(r"[,;]", spec) if part.strip()]
    items = list(spec.items()) if isinstance(spec, Mapping) else list(spec)
    out: list[tuple[str, float]] = []
    for item in items:
        if isinstance(item, str):
            name, eq, value = item.partition("=")
            if not eq:
                raise ConfigError(f"flight property {item.strip()!r} is not NAME=VALUE")
        elif isinstance(item, (tuple, list)) and len(item) == 2:
            name, value = item
        else:
            raise ConfigError(f"flight property {item!r} is not NAME=VALUE")
        name = str(name).strip()
        try:
            if isinstance(value, bool):
                raise ValueError
            v = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"flight property {name}: value {value!r} is not a number"
                              ) from None
        if not name or not math.isfinite(v):
            raise ConfigError(f"flight property {name or '?'}={value!r}: needs a name and a "
                              "finite value")
        if any(name == k for k, _ in out):
            raise ConfigError(f"flight property {name} is given twice")
        out.append((name, v))
    return tuple(out)


@dataclass(frozen=True)
class VehicleSample:
    """The pilot station's motion at model time ``t_s`` (s since the flight's start):
    specific force with gravity (m/s^2) and body rate (rad/s) in FLU body axes, and the
    attitude of the FLU body in local ENU as a unit quaternion ``x, y, z, w``."""

    t_s: float
    specific_force_m_s2: tuple[float, float, float]
    rate_rad_s: tuple[float, float, float]
    quat_xyzw: tuple[float, float, float, float]

    def imu_floats(self) -> list[float]:
        """``[f_x, f_y, f_z, p, q, r, qx, qy, qz, qw]`` (the IMU wire's order)."""
        return [*self.specific_force_m_s2, *self.rate_rad_s, *self.quat_xyzw]


#: The flight's own figures, SI: ``(key, JSBSim property, scale)``; a property the aircraft
#: lacks is left out.  Angles are JSBSim's (aerospace: FRD body in local NED).
FLIGHT_DATA: tuple[tuple[str, str, float], ...] = (
    ("time_s", "simulation/sim-time-sec", 1.0),
    ("altitude_msl_m", "position/h-sl-ft", FT_TO_M),
    ("altitude_agl_m", "position/h-agl-ft", FT_TO_M),
    ("airspeed_cas_m_s", "velocities/vc-kts", KNOT_TO_M_S),
    ("airspeed_true_m_s", "velocities/vtrue-kts", KNOT_TO_M_S),
    ("ground_speed_m_s", "velocities/vg-fps", FT_TO_M),
    ("climb_rate_m_s", "velocities/h-dot-fps", FT_TO_M),
    ("phi_rad", "attitude/phi-rad", 1.0),
    ("theta_rad", "attitude/theta-rad", 1.0),
    ("psi_rad", "attitude/psi-rad", 1.0),
    ("alpha_rad", "aero/alpha-rad", 1.0),
    ("beta_rad", "aero/beta-rad", 1.0),
    ("load_factor_nz", "accelerations/Nz", 1.0),
    ("latitude_deg", "position/lat-geod-deg", 1.0),
    ("longitude_deg", "position/long-gc-deg", 1.0),
    ("aileron_cmd_norm", "fcs/aileron-cmd-norm", 1.0),
    ("elevator_cmd_norm", "fcs/elevator-cmd-norm", 1.0),
    ("rudder_cmd_norm", "fcs/rudder-cmd-norm", 1.0),
    ("throttle_cmd_norm", "fcs/throttle-cmd-norm", 1.0),
    ("flap_cmd_norm", "fcs/flap-cmd-norm", 1.0),
    ("elevator_pos_rad", "fcs/elevator-pos-rad", 1.0),
    ("left_aileron_pos_rad", "fcs/left-aileron-pos-rad", 1.0),
    ("rudder_pos_rad", "fcs/rudder-pos-rad", 1.0),
)

_PILOT = ("accelerations/a-pilot-x-ft_sec2", "accelerations/a-pilot-y-ft_sec2",
          "accelerations/a-pilot-z-ft_sec2", "velocities/p-rad_sec", "velocities/q-rad_sec",
          "velocities/r-rad_sec", "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad")


def _jsbsim():
    try:
        import jsbsim
    except ImportError:
        raise FlightError(f"JSBSim is not installed: pip install '.[{EXTRA}]' (or pip install "
                          "jsbsim)") from None
    return jsbsim


def jsbsim_version() -> str:
    """The installed JSBSim's version; FlightError when it is missing."""
    return str(_jsbsim().__version__)


def data_root(root_dir: str = "") -> Path:
    """The JSBSim data root: ``root_dir``, or the one the jsbsim wheel ships."""
    root = Path(root_dir) if root_dir else Path(_jsbsim().get_default_root_dir())
    if not (root / "aircraft").is_dir():
        raise ConfigError(f"{root} is no JSBSim data root (it has no aircraft/ directory)")
    return root


def shipped_scripts(root_dir: str = "") -> list[str]:
    """The scripts of a data root, by name (``c1723``, ``rudder_kick``, ...)."""
    return sorted(p.stem for p in (data_root(root_dir) / "scripts").glob("*.xml"))


def resolve_script(script: str, root_dir: str = "") -> Path:
    """A script's file: an existing path as given, else a name in the data root's
    ``scripts/`` (with or without ``.xml``); ConfigError naming a few when it is neither."""
    p = Path(script)
    if p.is_file():
        return p.resolve()
    shipped = data_root(root_dir) / "scripts" / (p.name if p.suffix == ".xml"
                                                 else f"{p.name}.xml")
    if shipped.is_file() and len(p.parts) == 1:
        return shipped
    names = shipped_scripts(root_dir)
    known = [n for n in EXAMPLE_SCRIPTS if n in names] or names[:3]
    raise ConfigError(f"no JSBSim script {script!r}: neither a file nor one of the "
                      f"{len(names)} shipped (e.g. {', '.join(known)}; all: "
                      "stewart-emulator fly --list)")


def script_times(path: str | Path) -> tuple[float, float, float]:
    """``(start, end, dt)`` (s) of a script's ``<run>`` element (dt 0 when not given)."""
    text = Path(path).read_text(errors="replace")
    m = re.search(r"<run\b([^>]*)>", text)
    if m is None:
        raise ConfigError(f"{path}: no <run> element: not a JSBSim script")
    attrs = dict(re.findall(r'(\w+)\s*=\s*"([^"]*)"', m.group(1)))
    try:
        return (float(attrs.get("start", 0.0)), float(attrs["end"]),
                float(attrs.get("dt", 0.0)))
    except (KeyError, ValueError):
        raise ConfigError(f"{path}: the <run> element needs numeric start, end and dt "
                          f"attributes, has {attrs}") from None


def _aircraft(aircraft: str, root: Path) -> tuple[str, Path | None]:
    """``(model name, aircraft path or None)``: a shipped name, or a user's directory."""
    p = Path(aircraft)
    if p.is_dir() and (p / f"{p.name}.xml").is_file():
        return p.name, p.resolve().parent
    if len(p.parts) == 1 and (root / "aircraft" / p.name / f"{p.name}.xml").is_file():
        return p.name, None
    raise ConfigError(f"no JSBSim aircraft {aircraft!r}: neither a directory NAME holding "
                      f"NAME.xml nor one of {root / 'aircraft'}")


class _LogDispatch:
    """One JSBSim logger per thread (JSBSim keeps its logger thread-local) that hands each
    record to the flight being loaded or stepped."""

    def __init__(self, jsbsim) -> None:
        base = jsbsim.FGLogger
        dispatch = self

        class _Logger(base):
            def __init__(self) -> None:
                super().__init__()
                self.level, self.parts = 0, []

            def set_level(self, level) -> None:
                self.level, self.parts = int(level), []

            def file_location(self, filename, line) -> None:
                self.parts.append(f"{filename}:{line}: ")

            def message(self, message) -> None:
                self.parts.append(str(message))

            def format(self, fmt) -> None:
                pass

            def flush(self) -> None:
                text = "".join(self.parts).strip()
                self.parts = []
                if text and dispatch.target is not None:
                    try:
                        dispatch.target(self.level, text)
                    except Exception:  # noqa: BLE001  (never into JSBSim's C++ frames)
                        pass

        self.target: Callable[[int, str], None] | None = None
        self.logger = _Logger()
        jsbsim.set_logger(self.logger)


_DISPATCH = threading.local()


def _dispatch(jsbsim) -> _LogDispatch:
    d = getattr(_DISPATCH, "d", None)
    if d is None:
        d = _DISPATCH.d = _LogDispatch(jsbsim)
    return d


#: JSBSim's log levels (its LogLevel): records at WARN and above are warnings.
LOG_WARN = 3


class Flight:
    """A JSBSim flight stepped by the caller; see the module docstring.

    Parameters
    ----------
    cfg : what to fly.
    log : called with ``(level, text)`` for each JSBSim log record (JSBSim's levels:
        0 bulk .. 2 info, 3 warn, 4 error); by default they are dropped.

    Raises
    ------
    ConfigError : a script, aircraft or initialize file that cannot be found, or a
        ``start_s`` beyond the script's end.
    FlightError : JSBSim missing, or refusing to load or initialise the flight.
    """

    def __init__(self, cfg: FlightConfig,
                 log: Callable[[int, str], None] | None = None) -> None:
        jsbsim = _jsbsim()
        self.cfg = cfg
        self._log = log
        self._disp = _dispatch(jsbsim)
        self._disp.target = log
        root = data_root(cfg.root_dir)
        self.script_path = resolve_script(cfg.script, cfg.root_dir) if cfg.script else None
        self._times = script_times(self.script_path) if self.script_path else None
        self._fdm = jsbsim.FGFDMExec(str(root))
        self._fdm.set_debug_level(0)
        # a directory of the flight's own: a script with another aircraft, and any output
        # file the aircraft declares (JSBSim creates it at load, in its data root otherwise)
        self._work = tempfile.TemporaryDirectory(prefix="stewart_flight_")
        self._fdm.set_output_path(self._work.name)
        try:
            self._load(root)
            # no sockets (an aircraft's <input port=...>: a second flight could not bind it)
            # and no output files (its <output> CSV would land in JSBSim's data root)
            self._fdm.disable_input()
            self._fdm.disable_output()
            if not self._fdm.run_ic():
                raise FlightError(f"JSBSim could not initialise {cfg.describe()}")
            self._pm = self._fdm.get_property_manager()
            self.aircraft_name = str(self._fdm.get_aircraft().get_aircraft_name())
            for name, value in cfg.properties:
                self.require(name)
                self.set_property(name, value)
        except (RuntimeError, OSError) as exc:  # JSBSim's BaseError is a RuntimeError
            if isinstance(exc, StewartError):
                raise
            raise FlightError(f"JSBSim refused {cfg.describe()}: {exc}".splitlines()[0]
                              ) from exc
        self.dt_s = float(self._fdm.get_delta_t())
        self.rate_hz = 1.0 / self.dt_s
        pm = self._pm
        self._pilot = [pm.get_node(p) for p in _PILOT]
        self._data = [(k, pm.get_node(p), s) for k, p, s in FLIGHT_DATA if pm.hasNode(p)]
        self.planned_duration_s = self._plan()
        self.steps = 0
        self.finished = False
        self.ended_by = ""
        self._fast_forward()

    # -- loading ------------------------------------------------------------------------------
    def _load(self, root: Path) -> None:
        cfg, fdm = self.cfg, self._fdm
        dt = 1.0 / cfg.rate_hz if cfg.rate_hz else 0.0
        model, path = _aircraft(cfg.aircraft, root) if cfg.aircraft else ("", None)
        if path is not None:
            fdm.set_aircraft_path(str(path))
        if self.script_path is None:
            if not fdm.load_model(model):
                raise FlightError(f"JSBSim could not load aircraft {cfg.aircraft}")
            if dt:
                fdm.set_dt(dt)
            if not fdm.load_ic(cfg.initialize, True):
                raise ConfigError(f"no initialize file {cfg.initialize!r} for aircraft "
                                  f"{cfg.aircraft}")
            return
        script = self.script_path
        if model:  # the same script, its <use aircraft=...> replaced (a copy, in a temp dir)
            text = script.read_text(errors="replace")
            new, n = re.subn(r'(<use\b[^>]*\baircraft\s*=\s*")[^"]*(")',
                             lambda m: m.group(1) + model + m.group(2), text, count=1)
            if not n:
                raise ConfigError(f"{script}: no <use aircraft=...> to replace")
            script = Path(self._work.name) / script.name
            script.write_text(new)
        if not fdm.load_script(str(script), dt, cfg.initialize):
            raise FlightError(f"JSBSim could not load the script {self.script_path}")

    def _plan(self) -> float:
        """The flight's length from ``start_s`` (s): the script's end, or ``duration_s``."""
        cfg = self.cfg
        if self.script_path is None:
            return float(cfg.duration_s)
        start, end, _ = self._times
        left = end - start - cfg.start_s
        if left <= self.dt_s:
            raise ConfigError(f"start_s {cfg.start_s:g} s is beyond the end of "
                              f"{self.script_path.name} ({end - start:g} s)")
        return min(left, cfg.duration_s) if cfg.duration_s else left

    def _fast_forward(self) -> None:
        n = int(round(self.cfg.start_s / self.dt_s))
        for _ in range(n):
            if not self._fdm.run():
                raise ConfigError(f"{self.cfg.describe()} ended during its first "
                                  f"{self.cfg.start_s:g} s (start_s)")

    # -- stepping and reading -------------------------------------------------------------
    @property
    def model_time_s(self) -> float:
        """Model time since the flight's start (s): ``steps * dt`` exactly."""
        return self.steps * self.dt_s

    @property
    def jsbsim_time_s(self) -> float:
        """JSBSim's own simulation time (s, from the script's start, ``start_s`` included)."""
        return float(self._fdm.get_sim_time())

    def step(self) -> bool:
        """Advance one ``dt``; False (and :attr:`finished`) once the flight has ended: the
        script's end (or its ``simulation/terminate``) or :attr:`planned_duration_s`.
        A finished flight does not step again."""
        if self.finished:
            return False
        self._disp.target = self._log  # JSBSim's records now are this flight's
        if not self._fdm.run():
            self.finished, self.ended_by = True, "the script ended"
            return False
        self.steps += 1
        if self.model_time_s >= self.planned_duration_s - 0.5 * self.dt_s:
            self.finished, self.ended_by = True, "its duration"
        return not self.finished

    def imu_floats(self) -> list[float]:
        """The pilot station's motion now: ``[f_x, f_y, f_z, p, q, r, qx, qy, qz, qw]``
        (FLU, m/s^2 with gravity, rad/s; the attitude of the FLU body in local ENU)."""
        ax, ay, az, p, q, r, phi, theta, psi = (n.get_double_value() for n in self._pilot)
        f = frd_to_flu_scalar(ax, ay, az, FT_TO_M)
        w = frd_to_flu_scalar(p, q, r)
        return [*f, *w, *euler_to_quat_scalar(*ned_frd_euler_to_rep103(phi, theta, psi))]

    def sample(self) -> VehicleSample:
        """:meth:`imu_floats` as a record, at :attr:`model_time_s`."""
        v = self.imu_floats()
        return VehicleSample(self.model_time_s, tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:10]))

    def data(self) -> dict[str, float]:
        """The flight's own figures now (:data:`FLIGHT_DATA`, SI), with ``flight_time_s``
        (model time since the flight's start)."""
        out = {"flight_time_s": self.model_time_s}
        out.update({k: node.get_double_value() * s for k, node, s in self._data})
        return out

    def property(self, name: str) -> float:
        """Any JSBSim property's value (its own units); ConfigError when it does not exist."""
        self.require(name)
        return float(self._fdm[name])

    def require(self, name: str) -> None:
        if not self._pm.hasNode(name):
            raise ConfigError(f"{self.aircraft_name} has no JSBSim property {name!r}")

    def set_property(self, name: str, value: float) -> None:
        """Set a JSBSim property (a control: ``fcs/elevator-cmd-norm``, ...)."""
        self._fdm[name] = float(value)

    def close(self) -> None:
        """Release JSBSim and the flight's directory (also done when it is collected)."""
        self._fdm = None
        self._work.cleanup()

    def describe(self) -> str:
        return (f"{self.cfg.describe()}: {self.aircraft_name} at {self.rate_hz:g} Hz, "
                f"{self.planned_duration_s:g} s")
