"""A SITL session running in a background thread (real JSBSim, real sockets)."""

from __future__ import annotations

import threading

from tigris_companion.config import load_mission
from tigris_companion.sitl.runner import SitlSession, SitlSettings


class RunningSitl:
    """``with RunningSitl("udpin") as sitl:`` -> sitl.url is the companion-side URL."""

    def __init__(self, scheme: str = "udpin", speedup: float | None = 10.0, mission=None, **settings):
        self.session = SitlSession(mission or load_mission(), SitlSettings(mavlink_url=f"{scheme}:127.0.0.1:0",
                                                                           speedup=speedup, **settings))
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="sitl", daemon=True)

    @property
    def url(self) -> str:
        return self.session.link.local_url()

    def _run(self) -> None:
        try:
            self.session.run(stop=self._stop.is_set)
        except BaseException as err:  # surfaced in __exit__
            self._error = err

    def __enter__(self) -> RunningSitl:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=10.0)
        self.session.close()
        if self._error is not None:
            raise self._error
