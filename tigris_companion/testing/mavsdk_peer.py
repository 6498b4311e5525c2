"""MAVSDK's own mission server as a vehicle on loopback (the ``mavsdk`` wheel, MAVSDK 4.x, in-process).

``MavsdkMissionServer()`` listens on ``udpin://127.0.0.1:PORT`` as an autopilot component
(sysid 1, compid 1) with MAVSDK's ``MissionRawServer`` plugin: the real implementation of the
MAVSDK mission-transfer rules that ``Dialect`` MAVSDK and the test vehicle model. ``missions``
holds (result name, item count) for every incoming mission its callback reported. It says
nothing of its autopilot in its HEARTBEAT; the companion talks to it with the PX4 dialect.
Needs the ``mavsdk`` package (the ``test`` extra).
"""

from __future__ import annotations

from tigris_companion.free_ports import free_udp_ports


class MavsdkMissionServer:
    def __init__(self):
        from mavsdk.component_type import ComponentType
        from mavsdk.mavsdk import Configuration, Mavsdk
        from mavsdk.plugins.mission_raw_server.mission_raw_server import MissionRawServer

        (self.port,) = free_udp_ports(1)
        self._mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
        result = self._mavsdk.add_any_connection(f"udpin://127.0.0.1:{self.port}")
        if int(result) != 0:
            self._mavsdk.destroy()
            raise RuntimeError(f"MAVSDK could not listen on udp {self.port}: {result!r}")
        self._server = MissionRawServer(self._mavsdk.server_component())
        self.missions: list[tuple[str, int]] = []
        self._server.subscribe_incoming_mission(self._incoming)

    def _incoming(self, result, plan, _user_data) -> None:
        self.missions.append((result.name, 0 if plan is None else len(plan.mission_items)))

    @property
    def url(self) -> str:
        """Where the companion connects."""
        return f"udpout:127.0.0.1:{self.port}"

    def close(self) -> None:
        self._mavsdk.destroy()

    def __enter__(self) -> MavsdkMissionServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
