"""Writing a plan's next stretch while the aircraft flies (procedures, autopilot/procedure.py).

``write_stretch`` takes the safe way each autopilot allows (docs/mavlink.md, "In flight"):

- ArduPilot writes an upload into the mission it flies, item by item
  (MissionItemProtocol.cpp handle_mission_item -> replace_item), so a stretch goes into the
  region of slots the aircraft is not flying (``mission_slots.Slots``) with a partial write, is
  read back item by item, and only then made current (MAV_CMD_DO_SET_MISSION_CURRENT). The
  first upload, before the vehicle holds the slots, is a whole one; if the vehicle is in AUTO
  then (and the service may set AUTO again), it is first put in its loiter mode, so that it never
  flies a half-written mission.
- PX4 writes an upload into its inactive dataman slot and switches to it only when complete
  (mavlink_mission.cpp handle_mission_count: ``_transfer_dataman_id``; update_active_mission),
  so a whole upload of the stretch is atomic; the item to fly first is marked current in it
  (handle_mission_item_both: ``_transfer_current_seq``), and made current again if the aircraft
  passed it during the transfer.
- With ``loiter_during_transfer`` (for a mission server that keeps a failed upload's items as its
  mission, as MAVSDK's MissionRawServer does) the vehicle is put in its loiter mode for the
  transfer and back in AUTO once the stretch is verified.

``choose_current`` is asked, once the stretch is verified, which of its seqs to fly first (the
first waypoint still ahead of the aircraft).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from tigris_companion.autopilot.command_protocol import CommandTimeouts
from tigris_companion.autopilot.dialect import Dialect
from tigris_companion.autopilot.errors import CommandError, LinkError, MissionTransferError, VehicleMission
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.autopilot.mission_compare import differences
from tigris_companion.autopilot.mission_protocol import MissionReader, MissionUploader, Timeouts
from tigris_companion.autopilot.mission_slots import Slots, Stretch
from tigris_companion.autopilot.mission_upload import (UploadConfig, next_nav_seq, set_current_item, set_mode,
                                                       upload)
from tigris_companion.autopilot.procedure import Procedure
from tigris_companion.autopilot.session import VehicleSession


@dataclass(frozen=True)
class StretchConfig:
    timeouts: Timeouts = Timeouts()
    command_timeouts: CommandTimeouts = CommandTimeouts()
    set_auto: bool = False  # switch to AUTO once the stretch is current (the service's may_set_auto)
    loiter_during_transfer: bool = False  # hold the loiter mode for the transfer, AUTO again after it
    on_sent_whole: Callable[[], None] | None = None  # a whole upload's last item is about to go out


@dataclass
class StretchReport:
    """What the vehicle holds after a verified write: its mission as known (every verified item at its seq)."""

    known: list[MissionItem]
    flown: list[MissionItem]  # the stretch's items as the vehicle holds them, from its first to its loiter
    region: int | None  # the region the stretch is in (None: no slots)
    current_seq: int | None  # the seq made current; None: not confirmed (the stretch is held, verified, all the same)
    whole: bool  # a whole upload (not a partial write)
    mode: str | None = None
    stage_s: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def write_stretch(session: VehicleSession, stretch: Stretch, *, model: Dialect, slots: Slots | None,
                  known: list[MissionItem] | None, region: int, home: list[MissionItem], config: StretchConfig,
                  choose_current: Callable[[dict[int, int]], int],
                  progress: Callable[[str], None] = lambda line: None) -> Procedure[StretchReport]:
    """Write ``stretch`` (see the module docstring); ``known`` is what the vehicle holds as last verified
    (None: nothing of ours, a whole upload), ``region`` the one to write (the one not flown)."""
    if slots is not None and known is not None:
        return (yield from _partial(session, stretch, model, slots, known, region, config, choose_current, progress))
    return (yield from _whole(session, stretch, model, slots, home, config, choose_current, progress))


def _index_of(items: list[MissionItem], stretch: Stretch) -> dict[int, int]:
    """seq -> index on the plan path, for the stretch's waypoints as numbered in ``items``."""
    return {item.seq: index for item, index in zip(items, stretch.path_index) if index is not None}


def _partial(session: VehicleSession, stretch: Stretch, model: Dialect, slots: Slots, known: list[MissionItem],
             region: int, config: StretchConfig, choose_current, progress) -> Procedure[StretchReport]:
    clock, t0 = session.clock, session.clock()
    items = stretch.numbered_from(slots.start(region))
    flying = session.state.mission_seq
    if flying is not None and slots.region_of(flying) == region:  # never write where the aircraft flies
        raise MissionTransferError("count", f"the vehicle flies seq {flying}, inside region {region}",
                                   vehicle_mission=VehicleMission.OLD)
    uploader = MissionUploader(items, target_system=session.target_system, target_component=session.target_component,
                               timeouts=config.timeouts, dialect=model, first_seq=items[0].seq)
    try:
        uploader = yield uploader
    except LinkError as err:
        raise MissionTransferError("items", f"link: {err.reason}", vehicle_mission=VehicleMission.OLD) from err
    if uploader.error is not None and uploader.error.stage != "ack":
        raise replace_holds(uploader.error, VehicleMission.OLD)
    stages = {"write": clock() - t0}
    progress(f"wrote {len(items)} items at seq {items[0].seq} in {stages['write']:.2f} s "
             f"({uploader.ahead_sends} sends ahead)")
    t1 = clock()
    try:
        reader = yield MissionReader([i.seq for i in items], target_system=session.target_system,
                                     target_component=session.target_component, timeouts=config.timeouts)
    except LinkError as err:
        raise MissionTransferError("verify", f"link: {err.reason}", vehicle_mission=VehicleMission.OLD) from err
    if reader.error is not None:
        raise replace_holds(reader.error, VehicleMission.OLD)
    diffs = differences(items, reader.items, kind=model)
    if diffs:
        raise MissionTransferError("verify", f"the written stretch differs, {len(diffs)} field(s):\n  "
                                   + "\n  ".join(diffs), vehicle_mission=VehicleMission.OLD)
    stages["verify"] = clock() - t1
    by_seq = {i.seq: i for i in known}
    by_seq.update({i.seq: i for i in items})
    report = StretchReport(known=[by_seq[s] for s in sorted(by_seq)], flown=items, region=region, current_seq=-1,
                           whole=False, stage_s=stages)
    yield from _make_current(session, report, _index_of(items, stretch), items, model, config, choose_current,
                             progress)
    return report


def _whole(session: VehicleSession, stretch: Stretch, model: Dialect, slots: Slots | None, home: list[MissionItem],
           config: StretchConfig, choose_current, progress) -> Procedure[StretchReport]:
    if slots is not None:
        items = slots.whole(home, stretch)
        flown = stretch.numbered_from(slots.start(0))
    else:
        items = flown = stretch.numbered_from(0)
        marked = choose_current(_index_of(items, stretch))
        items = [replace(i, current=int(i.seq == marked and model.current_from_upload)) for i in items]
    stages: dict[str, float] = {}
    in_auto = session.state.custom_mode == model.auto_mode.custom_mode
    # (only where the service may set AUTO again: without, it commands no mode and only reports)
    hold = in_auto and config.set_auto and (config.loiter_during_transfer or
                                            (slots is not None and model.store_incrementally))
    if hold:  # never in AUTO over a half-written mission
        t0 = session.clock()
        yield from set_mode(session, model.loiter_mode, config.command_timeouts)
        stages["hold"] = session.clock() - t0
        progress(f"{model.loiter_mode.name} for the transfer")
    up = yield from upload(session, items, kind=model,
                           config=UploadConfig(timeouts=config.timeouts, command_timeouts=config.command_timeouts,
                                               on_sent_whole=config.on_sent_whole),
                           progress=progress)
    stages.update(up.stage_s)
    report = StretchReport(known=list(items), flown=flown, region=None if slots is None else 0, current_seq=-1,
                           whole=True, stage_s=stages, notes=up.notes)
    yield from _make_current(session, report, _index_of(flown, stretch), items, model,
                             config, choose_current, progress)
    return report


def _make_current(session: VehicleSession, report: StretchReport, index: dict[int, int], items: list[MissionItem],
                  model: Dialect, config: StretchConfig, choose_current, progress) -> Procedure[None]:
    """Make the first waypoint ahead current (confirmed by MISSION_CURRENT), then AUTO if asked."""
    t0 = session.clock()
    seq = choose_current(index)
    if session.state.mission_seq != seq:
        try:
            yield from set_current_item(session, seq, config.command_timeouts, reported_up_to=next_nav_seq(items, seq))
        except MissionTransferError as err:  # the stretch is held and verified; which item is current is not known
            report.notes.append(f"set current not confirmed: {err.reason}")
            progress(report.notes[-1])
            return
    report.current_seq = seq
    report.stage_s["set_current"] = session.clock() - t0
    progress(f"set current: MISSION_CURRENT = {seq}")
    if config.set_auto and session.state.custom_mode != model.auto_mode.custom_mode:
        t1 = session.clock()
        try:
            report.mode = yield from set_mode(session, model.auto_mode, config.command_timeouts)
        except CommandError as err:  # the stretch is held and verified, the command may have taken
            err.verified = report  # the run store keeps it as verified: the vehicle may fly it in AUTO
            raise
        report.stage_s["mode"] = session.clock() - t1


def replace_holds(error: MissionTransferError, holds: VehicleMission) -> MissionTransferError:
    """The same error, saying what the vehicle holds."""
    return error.with_vehicle_mission(holds, "the region the aircraft flies was not written")
