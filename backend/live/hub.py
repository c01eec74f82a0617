"""Fan-out of live messages from serial threads to every browser watching.

Serial links, fusion and the store run in threads; WebSockets live on uvicorn's asyncio
loop. `Hub.publish` may be called from any thread; each subscriber has a bounded queue so
a slow browser drops its own oldest messages instead of delaying the others (the store,
not the browser, is the record of a live session).
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from backend.live.messages import Message, SamplesBatch

SUBSCRIBER_QUEUE_LEN = 2000  # 20 s of records at 100 Hz


@dataclass(eq=False)
class Subscription:
    """One browser's view of one topic ('*' for all sessions); `may_see(topic)` is its reader's
    permission check, asked for each message (a session can change fleet when a board is plugged in)."""

    topic: str
    loop: asyncio.AbstractEventLoop
    may_see: Callable[[str], bool] | None = None
    queue: asyncio.Queue = field(default_factory=lambda: asyncio.Queue(SUBSCRIBER_QUEUE_LEN))
    dropped: int = 0

    def _put(self, message: str) -> None:
        if self.queue.full():
            try:
                self.queue.get_nowait()
                self.dropped += 1
            except asyncio.QueueEmpty:
                pass
        self.queue.put_nowait(message)

    async def get(self) -> str:
        """The next message, already JSON text."""
        return await self.queue.get()


class Hub:
    """Topic-based publish/subscribe; topics are live session ids."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._subs: set[Subscription] = set()

    def subscribe(self, topic: str = "*", may_see: Callable[[str], bool] | None = None) -> Subscription:
        """Call from the event loop the subscriber will read on."""
        sub = Subscription(topic=topic, loop=asyncio.get_running_loop(), may_see=may_see)
        with self._lock:
            self._subs.add(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        with self._lock:
            self._subs.discard(sub)

    @property
    def n_subscribers(self) -> int:
        with self._lock:
            return len(self._subs)

    def publish(self, topic: str, message: Message | SamplesBatch) -> None:
        """Thread-safe; never blocks the caller on a subscriber. Serialised once for all."""
        with self._lock:
            targets = [s for s in self._subs if s.topic in ("*", topic)]
        targets = [s for s in targets if s.may_see is None or s.may_see(topic)]
        if not targets:
            return
        text = message.to_json()
        for sub in targets:
            if sub.loop.is_closed():
                self.unsubscribe(sub)
                continue
            try:
                sub.loop.call_soon_threadsafe(sub._put, text)
            except RuntimeError:  # loop closed between the check and the call
                self.unsubscribe(sub)
