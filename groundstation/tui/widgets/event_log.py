"""The message log: the vehicle's STATUSTEXT, command acks and refusals, link events, with
their wall-clock times, coloured by severity (and marked, for monochrome terminals)."""

from __future__ import annotations

import time
from collections import deque

from rich.text import Text
from textual.events import Resize
from textual.widgets import RichLog

from groundstation.console.message_log import LogKind, LogLine

KIND_MARK = {
    LogKind.VEHICLE: "VEH",
    LogKind.ACK: "ACK",
    LogKind.REFUSED: "NO!",
    LogKind.LINK: "LNK",
    LogKind.INFO: "   ",
}


def line_text(line: LogLine) -> Text:
    """One log line: time, kind, text; errors bold red, warnings yellow."""
    style = "bold red" if line.severity <= 3 else "yellow" if line.severity == 4 else ""
    text = Text(time.strftime("%H:%M:%S ", time.localtime(line.wall)), style="dim")
    text.append(f"{KIND_MARK[line.kind]} ", style="bold")
    text.append(line.text, style=style)
    return text


class EventLog(RichLog):
    """The operator's messages, the new ones appended at each refresh."""

    def __init__(self, *, max_lines: int = 1000, id: str | None = None) -> None:
        super().__init__(max_lines=max_lines, wrap=True, min_width=20, id=id)
        self._pending: deque[LogLine] = deque(maxlen=max_lines)  # no more than it would keep

    def add(self, lines: list[LogLine]) -> None:
        """Write new lines; while hidden (another tab), when next shown: written now, they
        would be wrapped at `min_width`."""
        self._pending.extend(lines)
        if self.size.width > self.min_width:
            self._write_pending()

    def _write_pending(self) -> None:
        while self._pending:
            self.write(line_text(self._pending.popleft()))

    def on_resize(self, event: Resize) -> None:
        super().on_resize(event)
        self._write_pending()
