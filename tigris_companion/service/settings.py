"""The service settings file (`tigris-companion serve --config FILE`) -> validated, frozen settings.

Validated exactly like the mission file (tigris_companion/yaml_validation.py): unknown keys,
types and ranges are checked and every problem is reported at once with its key path, YAML
line and bad value in one `ConfigError`. Relative paths (`mission_file`, `data_dir`) are
relative to the settings file's directory. Documented key by key in docs/service.md.
Numbers must be finite; strings (URLs, paths) are bounded in length and may not hold NUL.
"""

from __future__ import annotations

import socket
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from tigris_companion.access import AccessError, AddressRule, parse_address_rule, read_key_file
from tigris_companion.autopilot.command_protocol import CommandTimeouts
from tigris_companion.autopilot.mission_protocol import Timeouts
from tigris_companion.belief.reward import DEFAULT_CONFIRM_THRESHOLD
from tigris_companion.config import AltitudeBand, Mission
from tigris_companion.errors import ConfigError, ExitCode, InputProblem
from tigris_companion.planning.limit import PlanningLimit, mission_planning_limit
from tigris_companion.planning.planners import PLANNERS
from tigris_companion.service.observations import FeedPolicy
from tigris_companion.service.data_dir import data_dir_problem
from tigris_companion.team.separation import Separation
from tigris_companion.yaml_validation import key_line
from tigris_companion.urls import UrlError, parse_feed_url, parse_url
from tigris_companion.yaml_validation import StrictModel, parse_yaml_model, read_config_text

Text = Annotated[str, Field(min_length=1, max_length=4096, pattern=r"^[^\x00]*$")]  # a URL or a path


class MissionTimeouts(StrictModel):
    """MAVLink mission-protocol resend timeouts (spec defaults); raise them on slow radios."""

    default_s: float = Field(default=Timeouts.default_s, gt=0, le=60)
    item_s: float = Field(default=Timeouts.item_s, gt=0, le=60)
    retries: int = Field(default=Timeouts.retries, ge=0, le=100)

    def protocol(self) -> Timeouts:
        return Timeouts(default_s=self.default_s, item_s=self.item_s, retries=self.retries)


class CommandTimeoutSettings(StrictModel):
    """COMMAND_LONG resend timeouts (mode changes, set current item)."""

    ack_s: float = Field(default=CommandTimeouts.ack_s, gt=0, le=60)
    retries: int = Field(default=CommandTimeouts.retries, ge=0, le=100)
    confirm_s: float = Field(default=CommandTimeouts.confirm_s, gt=0, le=120)

    def protocol(self) -> CommandTimeouts:
        return CommandTimeouts(ack_s=self.ack_s, retries=self.retries, confirm_s=self.confirm_s)


class LinkSettings(StrictModel):
    url: Text
    autopilot_system_id: int = Field(default=1, ge=1, le=255)
    autopilot_component_id: int = Field(default=1, ge=1, le=255)
    own_component_id: int = Field(default=191, ge=1, le=255)  # MAV_COMP_ID_ONBOARD_COMPUTER
    autopilot: Literal["auto", "ardupilot", "px4"] = "auto"  # auto: from the HEARTBEAT's autopilot field
    link_timeout_s: float = Field(default=5.0, gt=0, le=600)  # no message at all for this long = link lost
    telemetry_rate_hz: float = Field(default=10.0, gt=0, le=50)  # requested position/attitude rate
    mission_timeouts: MissionTimeouts = Field(default_factory=MissionTimeouts)
    command_timeouts: CommandTimeoutSettings = Field(default_factory=CommandTimeoutSettings)
    upload_timeout_s: float = Field(default=120.0, gt=0, le=3600)  # a whole upload + verify
    allow_from: list[str] | None = Field(default=None, min_length=1, max_length=16)  # udpin: HOST or HOST:PORT heard
    signing_key_file: str | None = Field(default=None, min_length=1)  # MAVLink 2 signing key (docs/deployment.md)

    def security(self) -> dict:
        """The Link's keyword arguments for who it hears: ``allow_from`` and ``signing_key``."""
        return {"allow_from": _rules(self.allow_from), "signing_key": _key("link.signing_key_file", self.signing_key_file)}

    @model_validator(mode="after")
    def _distinct_components(self):
        if self.own_component_id == self.autopilot_component_id:
            raise ValueError(f"own_component_id equals autopilot_component_id ({self.own_component_id})")
        return self


class ObservationSettings(StrictModel):
    url: Text = "udp:127.0.0.1:14600"  # where the camera's detector sends frames (docs/observation-feed.md)
    max_pose_gap_s: float = Field(default=0.5, gt=0, le=10)  # telemetry needed this close on both sides
    min_score: float = Field(default=0.0, ge=0, le=1)  # detections scoring lower count as no detection
    pending_timeout_s: float = Field(default=3.0, gt=0, le=60)  # a frame waits this long for telemetry [wall s]
    key_file: str | None = Field(default=None, min_length=1)  # HMAC-SHA256 feed key: every datagram is tagged
    camera_ids: list[str] | None = Field(default=None, min_length=1, max_length=16)  # only these cameras are heard
    allow_from: list[str] | None = Field(default=None, min_length=1, max_length=16)  # only these HOST or HOST:PORT
    replay_window_s: float = Field(default=10.0, gt=0, le=600)  # older than the camera's newest frame by more: replay
    confirm_threshold: float = Field(default=DEFAULT_CONFIRM_THRESHOLD, gt=0.5, lt=1)  # P(target in cell) that
    # confirms a target; the planner's find objective aims at it too (belief/reward.py)
    confirm_merge_m: float = Field(default=100.0, ge=0, le=2000)  # confirmed cells this close are one target [m]
    look_again_detections: int | None = Field(default=3, ge=1, le=100)  # this many in one place, unconfirmed:
    # a confirming pass (service/look_again.py); null: none
    look_again_after_s: float = Field(default=10.0, ge=0, le=3600)  # ... once the last of them is this old [s]

    def policy(self) -> FeedPolicy:
        """The feed's access policy (reads the key file)."""
        return FeedPolicy(key=_key("observations.key_file", self.key_file),
                          allow_from=_rules(self.allow_from),
                          camera_ids=None if self.camera_ids is None else frozenset(self.camera_ids),
                          replay_window_s=self.replay_window_s)


def _rules(texts: list[str] | None) -> tuple[AddressRule, ...] | None:
    return None if texts is None else tuple(parse_address_rule(t) for t in texts)


REPLAN_TRIGGERS = ("period_s", "on_detection", "entropy_drop_bits", "wind_change_m_s")


class ReplanSettings(StrictModel):
    replan: bool = True  # false: plan once at take-off and never replan (every trigger off)
    period_s: float | None = Field(default=60.0, gt=0, le=3600)  # null: no periodic replans
    min_interval_s: float = Field(default=10.0, ge=0, le=3600)  # at most one replan this often
    on_detection: bool = True
    entropy_drop_bits: float | None = Field(default=25.0, gt=0, le=1e9)  # null: not a trigger
    # replan when the wind planned with has changed this much (vector difference) since the last plan; null: not
    wind_change_m_s: float | None = Field(default=3.0, gt=0, le=100)
    # "estimate": plan trochoids in the wind the autopilot's estimate gives (autopilot/wind.py's rule);
    # "calm": plan as if the air were still (the planner before issue 28)
    wind: Literal["estimate", "calm"] = "estimate"
    planner: Literal[PLANNERS] = "tigris"
    planning_time_s: float | None = Field(default=None, gt=0, le=600)  # both null: the mission's planner limit
    planning_iterations: int | None = Field(default=None, gt=0, le=10_000_000)
    upload_time_s: float = Field(default=5.0, ge=0, le=600)  # expected upload time, added to the lookahead
    reuse_tree: bool = True

    @model_validator(mode="before")
    @classmethod
    def _plan_once(cls, data):
        """`replan: false` turns every trigger off; a trigger given beside it would never fire, so it is refused."""
        if not isinstance(data, dict) or data.get("replan") is not False:
            return data
        given = [k for k in REPLAN_TRIGGERS if k in data]
        if given:
            raise ValueError(f"replan is false (plan once, never replan): remove {', '.join(given)}")
        return {**data, "period_s": None, "on_detection": False, "entropy_drop_bits": None, "wind_change_m_s": None}

class UplinkSettings(StrictModel):
    """What is sent to the vehicle at a time (docs/service.md, "Uploads in flight")."""

    horizon_m: float = Field(default=2000.0, ge=200, le=100_000)  # the stretch of the plan the vehicle holds [m of path]
    extend_at_m: float = Field(default=800.0, ge=50, le=50_000)  # the next stretch is written when this much is left [m]
    region_items: int = Field(default=40, ge=8, le=300)  # slots of each of the two regions (ArduPilot)
    chord_tolerance_m: float = Field(default=10.0, gt=0, le=50)  # largest distance of the planned curve from the chords [m]
    loiter_during_transfer: bool = False  # hold the loiter mode during each transfer (MAVSDK-built vehicles)
    # the items' altitudes (docs/terrain.md): above home, AMSL, or (ArduPilot, over a mission's terrain) above
    # the terrain, which the autopilot then follows from its own terrain data
    altitude_frame: Literal["relative", "amsl", "terrain"] = "relative"

    @model_validator(mode="after")
    def _extend_within_horizon(self):
        if self.extend_at_m >= self.horizon_m:
            raise ValueError(f"extend_at_m ({self.extend_at_m}) must be below horizon_m ({self.horizon_m})")
        return self


class ControlSettings(StrictModel):
    may_set_auto: bool = True  # switch the vehicle to AUTO after the first verified upload
    may_retake_control: bool = False  # after an operator mode change, switch back to AUTO
    end_action: Literal["loiter", "rtl"] = "loiter"


class LimitSettings(StrictModel):
    max_items: int = Field(default=700, ge=3, le=65535)  # the autopilot's mission size limit
    altitude_agl_m: AltitudeBand | None = None  # null: the mission's vehicle.altitude_agl_m
    area_margin_m: float | None = Field(default=None, ge=0, le=5000)  # null: the mission's area.margin_m


class ShutdownSettings(StrictModel):
    graceful_timeout_s: float = Field(default=10.0, gt=0, le=300)  # SIGTERM -> exit, at most


class SeparationSettings(StrictModel):
    horizontal_m: float = Field(default=150.0, gt=0, le=10_000)  # closer than this over the ground ...
    vertical_m: float = Field(default=30.0, gt=0, le=1000)  # ... and this in height ...
    time_s: float = Field(default=30.0, ge=0, le=600)  # ... at times less than this apart: a conflict

    def rule(self) -> Separation:
        return Separation(self.horizontal_m, self.vertical_m, self.time_s)


class TeamSettings(StrictModel):
    """Several aircraft, one search (docs/team.md): this aircraft's name and its peers' team links."""

    aircraft_id: str = Field(min_length=1, max_length=32, pattern=r"^[A-Za-z0-9_.-]+$")  # unique in the team
    url: Text = "udp:0.0.0.0:14700"  # where this aircraft's team link listens
    peers: list[str] = Field(min_length=1, max_length=15)  # HOST:PORT of every other aircraft's team link
    key_file: str | None = Field(default=None, min_length=1)  # HMAC-SHA256 team key: every datagram is tagged
    digest_period_s: float = Field(default=2.0, gt=0, le=600)  # the digest and the plan, this often
    plan_looks_s: float | None = Field(default=180.0, gt=0, le=3600)  # the others' plans as looks this far
    # ahead [s]; null: plan as if they were not there (their frames still count)
    altitude_agl_m: AltitudeBand | None = None  # this aircraft's band, inside the mission's; null: the mission's
    separation: SeparationSettings = Field(default_factory=SeparationSettings)

    def peer_addresses(self) -> list[tuple[str, int]]:
        return [(r.host, r.port) for r in (parse_address_rule(p) for p in self.peers)]

    def key(self) -> bytes | None:
        return _key("team.key_file", self.key_file)


class Settings(StrictModel):
    link: LinkSettings
    mission_file: Text
    data_dir: Text
    observations: ObservationSettings = Field(default_factory=ObservationSettings)
    replanning: ReplanSettings = Field(default_factory=ReplanSettings)
    uplink: UplinkSettings = Field(default_factory=UplinkSettings)
    control: ControlSettings = Field(default_factory=ControlSettings)
    limits: LimitSettings = Field(default_factory=LimitSettings)
    shutdown: ShutdownSettings = Field(default_factory=ShutdownSettings)
    team: TeamSettings | None = None  # null: this aircraft searches alone

    @property
    def mission_path(self) -> Path:
        return Path(self.mission_file)

    @property
    def data_path(self) -> Path:
        return Path(self.data_dir)

    @property
    def observation_address(self) -> tuple[str, int]:
        """(host, port) of the observation feed; port 0 binds an OS-chosen port."""
        return parse_feed_url(self.observations.url, listen=True)


def _semantic_problems(s: Settings, base_dir: Path | None) -> list[InputProblem]:
    problems = []
    try:
        parse_url(s.link.url)
    except UrlError as err:
        problems.append(InputProblem("link.url", str(err)))
    try:
        parse_feed_url(s.observations.url, listen=True)
    except UrlError as err:
        problems.append(InputProblem("observations.url", str(err)))
    problems += _access_problems(s)
    if s.team is not None:
        problems += _team_problems(s.team)
    r = s.replanning
    if r.period_s is not None and r.period_s < r.min_interval_s:
        problems.append(InputProblem("replanning.period_s", f"{r.period_s} is shorter than min_interval_s ({r.min_interval_s})"))
    if base_dir is not None:
        try:
            found = (base_dir / s.mission_file).is_file()
        except OSError as err:  # e.g. a name too long
            problems.append(InputProblem("mission_file", f"cannot look at {(base_dir / s.mission_file)}: {err.strerror}"))
        else:
            if not found:
                problems.append(InputProblem("mission_file", f"no such file: {(base_dir / s.mission_file)}"))
    return problems


def _access_problems(s: Settings) -> list[InputProblem]:
    """The allow_from entries must be addresses (the key files are read when the service opens its sockets)."""
    problems = []
    for where, rules in (("link.allow_from", s.link.allow_from), ("observations.allow_from", s.observations.allow_from)):
        for k, text in enumerate(rules or ()):
            try:
                parse_address_rule(text)
            except AccessError as err:
                problems.append(InputProblem(f"{where}[{k}]", str(err)))
    return problems


def _team_problems(team: TeamSettings) -> list[InputProblem]:
    problems = []
    try:
        parse_feed_url(team.url, listen=True)
    except UrlError as err:
        problems.append(InputProblem("team.url", str(err)))
    for k, text in enumerate(team.peers):
        try:
            rule = parse_address_rule(text)
        except AccessError as err:
            problems.append(InputProblem(f"team.peers[{k}]", str(err)))
            continue
        if rule.port is None:
            problems.append(InputProblem(f"team.peers[{k}]", f"{text!r}: a peer is HOST:PORT (its team link's port)"))
    return problems


def _key(setting: str, path: str | None) -> bytes | None:
    """The key in ``path`` (None: no key); AccessError naming the ``setting`` if it cannot be used."""
    if path is None:
        return None
    try:
        return read_key_file(path)
    except AccessError as err:
        raise AccessError(f"{setting}: {err}") from None


def _resolved_key_files(s: Settings, base_dir: Path) -> dict:
    """The settings' link and observations sections with their key files relative to ``base_dir``."""
    def resolve(name: str | None) -> str | None:
        return None if name is None else str((base_dir / name).resolve())
    out = {"link": s.link.model_copy(update={"signing_key_file": resolve(s.link.signing_key_file)}),
           "observations": s.observations.model_copy(update={"key_file": resolve(s.observations.key_file)})}
    if s.team is not None:
        out["team"] = s.team.model_copy(update={"key_file": resolve(s.team.key_file)})
    return out


def parse_settings(text: str, source: str = "<settings>", base_dir: Path | None = None) -> Settings:
    """Validate settings YAML; raise ConfigError with every problem found.

    With `base_dir` (the settings file's directory), relative paths are resolved against it
    and the mission file must exist; without it, paths are kept as written and not checked.
    """
    settings = parse_yaml_model(text, Settings, source, semantic_check=lambda s: _semantic_problems(s, base_dir),
                                top_level_hint="a settings file is a mapping of keys (link, mission_file, data_dir, ...)")
    if base_dir is None:
        return settings
    return settings.model_copy(update={
        "mission_file": str((base_dir / settings.mission_file).resolve()),
        "data_dir": str((base_dir / settings.data_dir).resolve()),
        **_resolved_key_files(settings, base_dir),
    })


def load_settings(path: str | Path) -> Settings:
    """Load and validate a settings file (the mission file itself is loaded separately)."""
    path = Path(path)
    return parse_settings(read_config_text(path), source=str(path), base_dir=path.resolve().parent)


def check_against_mission(settings: Settings, mission: Mission, source: str) -> None:
    """Cross-checks with the mission: its altitude band must lie inside an overriding safety band, and
    the planning limit must have a time (how far ahead a replan starts, and how long the aircraft waits for one)."""
    problems = []
    band = settings.limits.altitude_agl_m
    mb = mission.vehicle.altitude_agl_m
    if band is not None and not band.min_m <= mb.min_m <= mb.max_m <= band.max_m:
        problems.append(InputProblem(
            "limits.altitude_agl_m",
            f"[{band.min_m}, {band.max_m}] m does not contain the mission's planning band [{mb.min_m}, {mb.max_m}] m"))
    tb = None if settings.team is None else settings.team.altitude_agl_m
    if tb is not None and not mb.min_m <= tb.min_m <= tb.max_m <= mb.max_m:
        problems.append(InputProblem(
            "team.altitude_agl_m", f"[{tb.min_m}, {tb.max_m}] m is not inside the mission's band [{mb.min_m}, {mb.max_m}] m"))
    if planning_limit(settings, mission).time_s is None:
        given = "mission's planner" if settings.replanning.planning_iterations is None else "replanning"
        problems.append(InputProblem("replanning.planning_time_s", f"the {given}.planning_iterations alone is no limit "
                                     "for the service, which needs a planning time too: give replanning.planning_time_s"))
    if problems:
        raise ConfigError(source, problems)


def planning_limit(settings: Settings, mission: Mission) -> PlanningLimit:
    """Each plan's compute, taken whole from one place: the settings' replanning.planning_time_s and
    planning_iterations when either is given, else the mission's planner.planning_time_s and planning_iterations."""
    r = settings.replanning
    if r.planning_time_s is None and r.planning_iterations is None:
        return mission_planning_limit(mission)
    return PlanningLimit(r.planning_time_s, r.planning_iterations)


def safety_band_m(settings: Settings, mission: Mission) -> tuple[float, float]:
    """The altitude band [m above ground] every uploaded item must respect."""
    band = settings.limits.altitude_agl_m or mission.vehicle.altitude_agl_m
    return band.min_m, band.max_m


def area_margin_m(settings: Settings, mission: Mission) -> float:
    """How far outside the search area an uploaded item may lie [m]."""
    m = settings.limits.area_margin_m
    return mission.area.margin_m if m is None else m


class UnusableSettingsError(ConfigError):
    """Valid settings that cannot be honoured on this machine now (a host that does not resolve, a port in use)."""

    exit_code = ExitCode.USAGE


def startup_problems(settings: Settings) -> list[InputProblem]:
    """What stops serve from honouring `settings` here and now: the link's host must resolve
    (tcp:, udpout:) and the observation address must be free to bind. Touches the network
    (name lookup, a bind released at once); serve calls it before opening anything."""
    problems = []
    endpoint = parse_url(settings.link.url)
    if endpoint.scheme in ("tcp", "udpout"):
        try:
            socket.getaddrinfo(endpoint.host, endpoint.port, socket.AF_INET)
        except (OSError, UnicodeError) as err:
            problems.append(InputProblem("link.url", f"host {endpoint.host!r} does not resolve: {getattr(err, 'strerror', None) or err}"))
    host, port = settings.observation_address
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind((host, port))
    except (OSError, UnicodeError, OverflowError) as err:
        problems.append(InputProblem("observations.url", f"cannot listen on {host}:{port}: {getattr(err, 'strerror', None) or err}"))
    finally:
        probe.close()
    return problems


def check_startup(settings: Settings, source: str) -> None:
    """UnusableSettingsError (exit code 2) listing every `startup_problems`; quiet if there is none."""
    problems = startup_problems(settings)
    if problems:
        raise UnusableSettingsError(source, problems)


def check_data_dir(settings: Settings, source: str) -> None:
    """ConfigError (exit code 3) naming `data_dir` and its line if serve cannot keep its runs there
    (service/data_dir.py); looks, creates nothing. Only serve needs the directory."""
    why = data_dir_problem(settings.data_path)
    if why is not None:
        raise ConfigError(source, [InputProblem("data_dir", why, key_line(source, "data_dir"))])
