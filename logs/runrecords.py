"""What a log's metadata and attachment records say about its run.

Shared by :class:`logs.logfile.LogInfo` (the file-level facts, read without the messages) and
:class:`logs.reader.LogData` (the whole log in memory): both hold the records as read.
"""

from __future__ import annotations

import json
from typing import Any

from logs import schemas


class RunRecords:
    """The run's records, from the ``metadata`` and ``attachments`` of a read log."""

    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]

    @property
    def run_metadata(self) -> dict[str, str]:
        """The ``hytrack.run`` metadata record (empty if absent)."""
        return self.metadata.get(schemas.RUN_METADATA_NAME, {})

    @property
    def config(self) -> dict[str, Any] | None:
        """The run's resolved config parsed from ``config_json``; None if absent or invalid."""
        text = self.run_metadata.get("config_json")
        if text is None:
            return None
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            return None
        return value if isinstance(value, dict) else None

    @property
    def config_toml(self) -> str | None:
        """The ``config.toml`` attachment as text (None if absent)."""
        data = self.attachments.get(schemas.CONFIG_ATTACHMENT_NAME)
        return None if data is None else data.decode("utf-8", errors="replace")
