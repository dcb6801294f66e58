"""A Foxglove WebSocket client for the live view's test and benchmark (tests/test_live.py,
benches/live_jitter.py): speaks the Foxglove SDK's protocol (subprotocol `foxglove.sdk.v1`) through
the `websockets` package, in a thread of its own."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
from typing import Any

import websockets

#: The MCAP log's channels, which the live view serves.
TOPICS = ["/state", "/reference", "/command", "/sliding", "/gains", "/counters"]


class Client:
    """A Foxglove WebSocket client in a thread: subscribes to every advertised channel and keeps
    each message's (topic, log time, JSON) until the server closes."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.channels: dict[int, dict[str, Any]] = {}
        self.messages: dict[str, list[tuple[int, dict[str, Any]]]] = {}
        self.subscribed = threading.Event()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as e:  # reported by the test, not lost in the thread
            self.error = e
            self.subscribed.set()

    async def _main(self) -> None:
        async with websockets.connect(self.url, subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
            assert ws.subprotocol == "foxglove.sdk.v1"
            by_sub: dict[int, str] = {}
            try:
                async for frame in ws:
                    if isinstance(frame, str):
                        msg = json.loads(frame)
                        if msg.get("op") == "advertise":
                            subs = []
                            for ch in msg["channels"]:
                                self.channels[ch["id"]] = ch
                                sid = len(by_sub) + 1
                                by_sub[sid] = ch["topic"]
                                subs.append({"id": sid, "channelId": ch["id"]})
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                            if len(by_sub) >= len(TOPICS):
                                self.subscribed.set()
                        continue
                    if frame[0] == 1:  # message data: subscription id, log time (ns), payload
                        sid, at = struct.unpack_from("<IQ", frame, 1)
                        self.messages.setdefault(by_sub[sid], []).append((at, json.loads(frame[13:])))
            except websockets.ConnectionClosed:
                pass
