"""The run served live on the Foxglove WebSocket protocol (``foxglove-sdk``).

:class:`LiveServer` starts the SDK's server (its own threads: nothing here blocks a caller)
and registers a channel per topic of :data:`logs.schemas.TOPICS`, with the topic's schema as
the log has it: the numeric topics CDR with their ``ros2msg`` schemas, the others JSON with
their JSON Schemas (``foxglove.PoseInFrame``, ``foxglove.FrameTransform``, ``foxglove.Log``
for the poses, ``/tf`` and ``/log``). A client (the Foxglove app, Lichtblick, any
``@foxglove/ws-protocol`` client) sees what ``run.mcap`` holds, message for message, as it
is written: :meth:`LiveServer.tee` has the signature of :class:`logs.writer.TelemetryWriter`'s
``tee`` and takes each message's bytes as they go into the log. Log times are the log's:
simulated time [ns].

Nothing can be sent back: the server advertises no capability (no client publishing, no
parameters, no services), so a Foxglove client watches and cannot command.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from base.errors import HytrackError
from logs import schemas

__all__ = ["BACKLOG_MESSAGES", "LiveServer", "LiveServerError", "parse_address"]

BACKLOG_MESSAGES = 1 << 15
"""Messages the server queues per client before it drops the oldest (the SDK's default, 1024,
is four controller steps' worth of a few milliseconds at 250 Hz times seven topics)."""
DEFAULT_HOST = "127.0.0.1"


class LiveServerError(HytrackError, RuntimeError):
    """The Foxglove server cannot be started (no ``foxglove-sdk``, a port in use)."""


def parse_address(text: str) -> tuple[str, int]:
    """``"[HOST:]PORT"`` -> ``(host, port)``; the host is loopback unless given. Raises
    ValueError with a message naming what is wrong."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host = DEFAULT_HOST
    host = host.strip("[]")
    if not host:
        raise ValueError(f"{text!r}: expected [HOST:]PORT")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"{text!r}: port {port_text!r} is not a number") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"{text!r}: port {port} out of 0..65535")
    return host, port


class LiveServer:
    """A Foxglove WebSocket server with the log's channels.

    Parameters
    ----------
    host, port
        Where to listen (port 0: any free one, :attr:`port` says which).
    topics
        The channels to offer: topic -> :class:`logs.schemas.TopicSpec` (default: every
        topic of the log, :data:`logs.schemas.TOPICS`).
    name
        The server's name, as clients show it.
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        topics: Mapping[str, schemas.TopicSpec] | None = None,
        name: str = "hytrack",
    ) -> None:
        try:
            import foxglove
        except ImportError as exc:  # pragma: no cover - a dependency of the package
            raise LiveServerError(f"foxglove-sdk is not installed ({exc})") from None
        self._foxglove = foxglove
        self._context = foxglove.Context()
        self.channels: dict[str, Any] = {}
        for topic, spec in (topics if topics is not None else schemas.TOPICS).items():
            self.channels[topic] = self.add_channel(spec)
        try:
            self._server = foxglove.start_server(
                name=name,
                host=host,
                port=port,
                context=self._context,
                message_backlog_size=BACKLOG_MESSAGES,
            )
        except Exception as exc:  # the SDK raises its own error type for a busy port
            raise LiveServerError(f"cannot serve Foxglove on {host}:{port}: {exc}") from None
        self.host = host
        self.port = int(self._server.port)
        self._by_id: dict[int, Any] = {}
        self.dropped = 0
        """Messages :meth:`publish` could not encode."""

    def add_channel(self, spec: schemas.TopicSpec) -> Any:
        """A channel of the topic ``spec`` describes, with its schema as the log holds it."""
        fg = self._foxglove
        schema = fg.Schema(
            name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_bytes
        )
        return fg.Channel(
            spec.topic,
            schema=schema,
            message_encoding=spec.message_encoding,
            context=self._context,
        )

    def bind_ids(self, channel_ids: Mapping[str, int]) -> None:
        """The log's channel ids by topic (:meth:`logs.writer.TelemetryWriter.channel_id`),
        so that :meth:`tee` knows a message's channel by its id."""
        self._by_id = {
            cid: self.channels[t] for t, cid in channel_ids.items() if t in self.channels
        }

    def tee(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        """Publish one message of the log: its channel id, log time [ns] and bytes."""
        channel = self._by_id.get(channel_id)
        if channel is not None:
            channel.log(bytes(data), log_time=log_time_ns)

    def publish(self, topic: str, log_time_ns: int, message: Mapping[str, Any]) -> bool:
        """Publish a JSON message on ``topic`` (a channel of JSON encoding); a message JSON
        cannot carry (a NaN or an infinity: what a sender of garbage may cause) or a time
        out of range is dropped and counted (:attr:`dropped`), and False returned."""
        try:
            data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode()
            if not 0 <= log_time_ns < 1 << 64:
                raise ValueError(f"log time {log_time_ns} ns out of range")
        except (ValueError, TypeError):
            self.dropped += 1
            return False
        self.channels[topic].log(data, log_time=log_time_ns)
        return True

    @property
    def beyond_loopback(self) -> bool:
        """Bound where other machines may reach it (the server has no access control)."""
        import ipaddress

        try:
            return not ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return self.host != "localhost"

    def notice(self, program: str) -> str:
        """The line a command prints when it starts serving."""
        line = f"{program}: Foxglove live at {self.url} (open connection > Foxglove WebSocket)"
        if self.beyond_loopback:
            line += (
                f"; {self.host} is not loopback and the Foxglove server has no access control:"
                " whoever reaches the port sees the flight (read-only)"
            )
        return line

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def close(self) -> None:
        self._server.stop()
