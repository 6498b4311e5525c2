"""Upload a mission the careful way, over a live ``VehicleSession``.

Stages, each reported through ``progress``: upload (MISSION_COUNT ... MISSION_ACK; a transfer
the vehicle abandons, in silence or with OPERATION_CANCELLED, is started again, up to
``transfer_attempts``), verify (download and compare through the dialect's storage model, every
differing field named), set current (MAV_CMD_DO_SET_MISSION_CURRENT, MISSION_SET_CURRENT as
fallback, confirmed by MISSION_CURRENT), and optionally mode AUTO (MAV_CMD_DO_SET_MODE,
confirmed by HEARTBEAT). AUTO is not set over a mode change made during the upload by someone
else (another ground station, a failsafe): their choice stands. Any failure raises a named
error; for mission errors ``vehicle_mission`` says whether the vehicle holds the new mission,
the old one, or an unknown mix. When the outcome of an upload is unknown and the link still
works, the mission is downloaded to settle it: a lost final ACK with an exact read-back counts
as uploaded.

Each operation is a procedure (``autopilot/procedure.py``): ``upload``, ``download``,
``set_current_item`` and ``set_mode`` yield their protocol machines, so the service steps them
from its loop; ``upload_mission``, ``download_mission``, ``command_current_item`` and
``set_auto_mode`` run them to their end for the CLI.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from tigris_companion.autopilot.command_protocol import CommandTimeouts, CommandTransaction
from tigris_companion.autopilot.dialect import Dialect, ModeRequest, dialect
from tigris_companion.autopilot.errors import CommandError, LinkError, MissionTransferError, VehicleMission
from tigris_companion.autopilot.mavlink_ids import MavCmd, MavResult
from tigris_companion.autopilot.messages import MissionItem, msg
from tigris_companion.autopilot.mission_compare import differences
from tigris_companion.autopilot.mission_protocol import MissionDownloader, MissionReader, MissionUploader, Timeouts
from tigris_companion.autopilot.procedure import Await, Procedure, run
from tigris_companion.autopilot.session import VehicleSession


@dataclass(frozen=True)
class UploadConfig:
    timeouts: Timeouts = Timeouts()
    command_timeouts: CommandTimeouts = CommandTimeouts()
    verify: bool = True
    set_current: int | None = None  # seq to make current after the verified upload (None: skip)
    set_auto: bool = False  # switch to AUTO after the verified upload, unless the mode changed meanwhile
    timeout_s: float = 120.0  # the whole operation's deadline [s]
    transfer_attempts: int = 5  # transfers started (MISSION_COUNT, or MISSION_REQUEST_LIST to verify) when the vehicle abandons one
    on_sent_whole: Callable[[], None] | None = None  # the last item is about to go out (MissionUploader.on_last_item)

    def __post_init__(self) -> None:
        if self.transfer_attempts < 1:
            raise ValueError(f"transfer_attempts must be >= 1, got {self.transfer_attempts!r}")


@dataclass
class UploadReport:
    items: int
    ack_received: bool = False
    verified: bool = False
    current_seq: int | None = None
    mode: str | None = None
    stage_s: dict[str, float] = field(default_factory=dict)
    upload_resends: int = 0
    upload_attempts: int = 0
    download_resends: int = 0
    notes: list[str] = field(default_factory=list)


def _downloader(session: VehicleSession, timeouts: Timeouts) -> MissionDownloader:
    return MissionDownloader(target_system=session.target_system, target_component=session.target_component,
                             timeouts=timeouts)


def _reader(session: VehicleSession, items: list[MissionItem], timeouts: Timeouts) -> MissionReader:
    """Reads back every item but a home at seq 0 (the vehicle returns its current home there)."""
    return MissionReader([i.seq for i in items if i.seq > 0], target_system=session.target_system,
                         target_component=session.target_component, timeouts=timeouts)


def download(session: VehicleSession, *, timeouts: Timeouts = Timeouts()) -> Procedure[list[MissionItem]]:
    """The vehicle's mission; MissionTransferError on failure."""
    try:
        down = yield _downloader(session, timeouts)
    except LinkError as err:
        raise MissionTransferError("download", f"link: {err.reason}") from err
    if down.error is not None:
        raise down.error
    return down.items


def download_mission(session: VehicleSession, *, timeouts: Timeouts = Timeouts(), timeout_s: float = 60.0) -> list[MissionItem]:
    """``download`` run to its end."""
    return run(session, download(session, timeouts=timeouts), deadline_s=session.clock() + timeout_s)


def _settle(session: VehicleSession, items: list[MissionItem], error: MissionTransferError, model: Dialect,
            timeouts: Timeouts) -> Procedure[MissionTransferError | None]:
    """Download after an unclear failure: None if the vehicle provably holds ``items``."""
    try:
        down = yield _downloader(session, timeouts)
    except LinkError:
        return error
    if down.error is not None:
        return error.with_vehicle_mission(VehicleMission.UNKNOWN, "read-back also failed")
    if not differences(items, down.items, kind=model):
        return None
    return error.with_vehicle_mission(VehicleMission.UNKNOWN, "the read-back differs from the new mission")


def _read_back(session: VehicleSession, items: list[MissionItem], model: Dialect, config: UploadConfig,
               progress: Callable[[str], None]) -> Procedure[MissionDownloader | MissionReader]:
    """The verify stage's read: item by item where the vehicle answers any item, else a download,
    started again after a timeout while the link holds, up to ``transfer_attempts``. A MAVSDK
    server gives a download up after 5 requests for one item, counting our re-requests, and then
    answers none of that transfer's (mavlink_mission_transfer_server.cpp); a new
    MISSION_REQUEST_LIST starts a transfer of its own."""
    for attempt in range(1, config.transfer_attempts + 1):
        try:
            down = yield (_reader(session, items, config.timeouts) if model.reads_any_item
                          else _downloader(session, config.timeouts))
        except LinkError as err:
            raise MissionTransferError("verify", f"link: {err.reason}", vehicle_mission=VehicleMission.UNKNOWN) from err
        err = down.error
        if err is None or err.result is not None or attempt == config.transfer_attempts or session.link_lost():
            return down
        progress(f"verify: {err.reason}; reading again ({attempt + 1} of {config.transfer_attempts})")


def _abandoned(err: MissionTransferError) -> bool:
    """The vehicle gave the transfer up midway: silence, or ArduPilot's OPERATION_CANCELLED after
    8 s without an item (MissionItemProtocol.cpp update()). Any other error ACK stands."""
    return err.stage == "items" and err.result in (None, "MAV_MISSION_OPERATION_CANCELLED")


def _transfer(session: VehicleSession, items: list[MissionItem], model: Dialect, config: UploadConfig,
              report: UploadReport, progress: Callable[[str], None]) -> Procedure[MissionUploader]:
    """MISSION_COUNT ... MISSION_ACK; a transfer the vehicle abandoned is started again (a MAVSDK
    server gives up without an ACK after 5 requests for one item, ArduPilot with
    OPERATION_CANCELLED after 8 s without an item)."""
    attempt = 0
    while True:
        attempt += 1
        report.upload_attempts = attempt
        uploader = MissionUploader(items, target_system=session.target_system,
                                   target_component=session.target_component, timeouts=config.timeouts,
                                   dialect=model, on_last_item=config.on_sent_whole)
        try:
            yield uploader
        except LinkError as err:
            holds = VehicleMission.OLD if uploader.requests_seen == 0 and attempt == 1 else VehicleMission.UNKNOWN
            raise MissionTransferError(uploader.stage, f"link: {err.reason}",
                                       seq=uploader.last_requested if uploader.requests_seen else None,
                                       vehicle_mission=holds) from err
        report.upload_resends += uploader.resends
        err = uploader.error
        if err is None or not _abandoned(err) or attempt == config.transfer_attempts or session.link_lost():
            return uploader
        progress(f"upload: {err.reason}; starting the transfer again ({attempt + 1} of {config.transfer_attempts})")


def upload(session: VehicleSession, items: list[MissionItem], *, kind: str | Dialect,
           config: UploadConfig = UploadConfig(),
           progress: Callable[[str], None] = lambda line: None) -> Procedure[UploadReport]:
    """Upload, verify, set current, set mode (see the module docstring). ``kind`` names the dialect."""
    clock = session.clock
    model = dialect(kind)
    report = UploadReport(items=len(items))
    mode_at_start = session.state.custom_mode

    # 1. upload
    t0 = clock()
    progress(f"upload: sending {len(items)} items")
    uploader = yield from _transfer(session, items, model, config, report, progress)
    report.stage_s["upload"] = clock() - t0
    if uploader.error is not None:
        err = uploader.error
        if err.stage == "ack" and not session.link_lost():
            progress(f"upload: {err.reason}; reading the mission back to see what the vehicle holds")
            settled = yield from _settle(session, items, err, model, config.timeouts)
            if settled is not None:
                raise settled from None
            report.notes.append("final MISSION_ACK lost; the read-back proves the vehicle holds the new mission")
            report.verified = True
        else:
            raise err
    else:
        report.ack_received = True
    progress(f"upload: {'MAV_MISSION_ACCEPTED' if report.ack_received else 'no ACK, read-back identical'}"
             f" in {report.stage_s['upload']:.2f} s ({uploader.resends} resends)")

    # 2. verify (a vehicle that answers any item is read item by item, several requests out at once)
    if config.verify and not report.verified:
        t0 = clock()
        down = yield from _read_back(session, items, model, config, progress)
        if down.error is not None:
            raise down.error.with_vehicle_mission(VehicleMission.UNKNOWN, "the upload was acknowledged but cannot be read back")
        diffs = differences([i for i in items if i.seq > 0 or not model.reads_any_item], down.items, kind=model)
        if diffs:
            raise MissionTransferError("verify", f"downloaded mission differs from what {model.name} stores, "
                                       f"{len(diffs)} field(s):\n  " + "\n  ".join(diffs),
                                       vehicle_mission=VehicleMission.UNKNOWN)
        report.verified = True
        report.download_resends = down.resends
        report.stage_s["verify"] = clock() - t0
        progress(f"verify: {len(down.items)} items match in {report.stage_s['verify']:.2f} s")

    # 3. set current
    if config.set_current is not None:
        t0 = clock()
        report.current_seq = yield from set_current_item(session, config.set_current, config.command_timeouts,
                                                         reported_up_to=next_nav_seq(items, config.set_current))
        report.stage_s["set_current"] = clock() - t0
        progress(f"set current: MISSION_CURRENT = {report.current_seq}")

    # 4. mode
    if config.set_auto and _switched_by_someone_else(session, model, mode_at_start):
        report.notes.append(f"AUTO not set: the vehicle changed to {session.state.mode} during the upload "
                            f"(another ground station or a failsafe), and that mode stands")
        progress(f"mode: {report.notes[-1]}")
    elif config.set_auto:
        t0 = clock()
        try:
            report.mode = yield from set_mode(session, model.auto_mode, config.command_timeouts)
        except CommandError as err:
            raise CommandError(err.command, err.stage, f"{err.reason} (the vehicle holds the new, verified "
                               f"mission; only the mode change failed)", result=err.result) from err
        report.stage_s["mode"] = clock() - t0
        progress(f"mode: {report.mode} confirmed by HEARTBEAT")
    return report


def upload_mission(session: VehicleSession, items: list[MissionItem], *, kind: str | Dialect,
                   config: UploadConfig = UploadConfig(),
                   progress: Callable[[str], None] = lambda line: None) -> UploadReport:
    """``upload`` run to its end, within ``config.timeout_s``."""
    return run(session, upload(session, items, kind=kind, config=config, progress=progress),
               deadline_s=session.clock() + config.timeout_s)


def _switched_by_someone_else(session: VehicleSession, model: Dialect, mode_at_start: int | None) -> bool:
    """The vehicle's newest mode is neither the one it had as the upload began nor AUTO."""
    now = session.state.custom_mode
    return mode_at_start is not None and now not in (mode_at_start, model.auto_mode.custom_mode)


NAV_COMMAND_LAST = 95  # MAV_CMD ids below this are NAV commands (MAV_CMD_NAV_LAST)


def next_nav_seq(items: list[MissionItem], seq: int) -> int:
    """The first NAV item at or after ``seq`` (``seq`` itself if there is none)."""
    return next((i.seq for i in items if i.seq >= seq and i.command < NAV_COMMAND_LAST), seq)


def set_current_item(session: VehicleSession, seq: int, timeouts: CommandTimeouts,
                     reported_up_to: int | None = None) -> Procedure[int]:
    """Make ``seq`` current; confirmed by MISSION_CURRENT. MissionTransferError on failure.

    A vehicle in AUTO runs DO items at once and reports the NAV item after them (ArduPilot does),
    so any MISSION_CURRENT from ``seq`` to ``reported_up_to`` confirms. Returns ``seq``.
    """
    highest = seq if reported_up_to is None else max(seq, reported_up_to)

    def confirmed(m) -> bool:
        return m.name == "MISSION_CURRENT" and seq <= int(m["seq"]) <= highest

    try:
        if not session.set_current_by_message:
            txn = yield session.transaction(MavCmd.DO_SET_MISSION_CURRENT, (seq,), confirm=confirmed,
                                            require_ack=True, timeouts=timeouts)
            if txn.succeeded:
                return seq
            if txn.result not in (None, MavResult.UNSUPPORTED):
                raise MissionTransferError("set_current", txn.error.reason, seq=seq, result=txn.error.result,
                                           vehicle_mission=VehicleMission.NEW)
        # fallback for autopilots without the command (MAVSDK's MissionRawServer handles only the
        # message: mission_raw_server_impl.cpp process_mission_set_current): MISSION_SET_CURRENT,
        # used straight away from then on
        fallback = msg("MISSION_SET_CURRENT", target_system=session.target_system,
                       target_component=session.target_component, seq=seq)
        waited = yield Await(fallback, confirmed, period_s=timeouts.ack_s, attempts=timeouts.retries + 1)
        if waited.matched is not None:
            session.set_current_by_message = True
            return seq
    except LinkError as err:
        raise MissionTransferError("set_current", f"link: {err.reason}", seq=seq,
                                   vehicle_mission=VehicleMission.NEW) from err
    raise MissionTransferError("set_current", "no MISSION_CURRENT confirming the new item", seq=seq,
                               vehicle_mission=VehicleMission.NEW)


def command_current_item(session: VehicleSession, seq: int, timeouts: CommandTimeouts, deadline_s: float,
                         reported_up_to: int | None = None) -> int:
    """``set_current_item`` run to its end."""
    return run(session, set_current_item(session, seq, timeouts, reported_up_to), deadline_s=deadline_s)


def set_mode(session: VehicleSession, request: ModeRequest, timeouts: CommandTimeouts) -> Procedure[str]:
    """Switch to ``request``'s mode; confirmed by the HEARTBEAT's custom_mode. CommandError on failure."""

    def confirmed(m) -> bool:
        return m.name == "HEARTBEAT" and int(m["custom_mode"]) == request.custom_mode

    session.commanded_custom_mode = request.custom_mode  # sent, it may take even if unconfirmed
    try:
        txn: CommandTransaction = yield session.transaction(MavCmd.DO_SET_MODE, request.params, confirm=confirmed,
                                                            timeouts=timeouts)
    except LinkError as err:
        raise CommandError("MAV_CMD_DO_SET_MODE", "link", err.reason) from err
    if txn.error is not None:
        raise txn.error
    return request.name


def set_auto_mode(session: VehicleSession, kind: str | Dialect, timeouts: CommandTimeouts, deadline_s: float) -> str:
    """``set_mode`` to AUTO, run to its end."""
    return run(session, set_mode(session, dialect(kind).auto_mode, timeouts), deadline_s=deadline_s)
