"""The observation feed's bounded memory: repeated frames, and the frames waiting for telemetry per source."""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Callable
from enum import Enum

from tigris_companion.feed.wire import Frame


class _Dedup:
    """Recent (camera, frame_id) -> capture time, bounded in cameras and in ids per camera."""

    def __init__(self, ids_per_camera: int = 4096, cameras: int = 16):
        self.ids_per_camera = ids_per_camera
        self.cameras = cameras
        self._seen: OrderedDict[str, OrderedDict[int, float]] = OrderedDict()

    def is_repeat(self, frame: Frame) -> bool:
        """True for a frame_id seen before with the same capture time; records the frame otherwise.

        The same id with another capture time is a new frame (the camera restarted its count).
        """
        ids = self._seen.get(frame.camera_id)
        if ids is None:
            ids = self._seen[frame.camera_id] = OrderedDict()
            if len(self._seen) > self.cameras:
                self._seen.popitem(last=False)
        self._seen.move_to_end(frame.camera_id)
        previous = ids.get(frame.frame_id)
        if previous is not None and abs(previous - frame.capture_time_unix_s) < 1e-3:
            return True
        ids[frame.frame_id] = frame.capture_time_unix_s
        ids.move_to_end(frame.frame_id)
        if len(ids) > self.ids_per_camera:
            ids.popitem(last=False)
        return False


class _Verdict(Enum):
    TAKE = "take"  # posed: out of the queue, to the belief
    WAIT = "wait"  # not yet posable: stays at the front, the source waits for the next pass
    DROP = "drop"  # never posable: out of the queue


class _SourceQueues:
    """Frames waiting for telemetry, one queue per source address: a quota each, a bounded number of sources.

    A source over its quota loses its own oldest frame; a new source when `max_sources` are waiting
    evicts the longest queue. `serve` looks at the queues' fronts in turn, so each pass costs a
    bounded number of pose lookups and every source gets its share. A flood from one address
    therefore costs the other sources nothing.
    """

    def __init__(self, quota: int, max_sources: int):
        self.quota = quota
        self.max_sources = max_sources
        self._queues: dict[tuple[str, int], deque[tuple[float, Frame]]] = {}
        self._turn = 0

    def __len__(self) -> int:
        return sum(len(q) for q in self._queues.values())

    def push(self, source: tuple[str, int], arrived_s: float, frame: Frame) -> list[Frame]:
        """Queue a frame; returns the frames pushed out to make room."""
        evicted: list[Frame] = []
        queue = self._queues.get(source)
        if queue is None:
            if len(self._queues) >= self.max_sources:
                longest = max(self._queues, key=lambda k: len(self._queues[k]))
                evicted += [f for _, f in self._queues.pop(longest)]
            queue = self._queues[source] = deque()
        queue.append((arrived_s, frame))
        if len(queue) > self.quota:
            evicted.append(queue.popleft()[1])
        return evicted

    def serve(self, verdict: Callable[[float, Frame], _Verdict], budget: int) -> None:
        """Offer queue fronts to `verdict`, one source after the other, at most `budget` frames in all."""
        sources = list(self._queues)
        k = self._turn % len(sources) if sources else 0
        active = sources[k:] + sources[:k]  # a different source goes first each pass
        self._turn += 1
        while active and budget > 0:
            still = []
            for source in active:
                if budget == 0:
                    break
                budget -= 1
                queue = self._queues[source]
                arrived_s, frame = queue[0]
                if verdict(arrived_s, frame) is _Verdict.WAIT:
                    continue
                queue.popleft()
                if queue:
                    still.append(source)
                else:
                    del self._queues[source]
            active = still
