"""The message log: the vehicle's STATUSTEXT, command acks and refusals, link events, with
their wall-clock times, coloured by severity (and marked, for monochrome terminals)."""

from __future__ import annotations

import time

from rich.text import Text
from textual.widgets import RichLog

from groundstation.operator import LogLine, Operator

KIND_MARK = {"vehicle": "VEH", "ack": "ACK", "refused": "NO!", "link": "LNK", "info": "   "}


def line_text(line: LogLine) -> Text:
    """One log line: time, kind, text; errors bold red, warnings yellow."""
    style = "bold red" if line.severity <= 3 else "yellow" if line.severity == 4 else ""
    text = Text(time.strftime("%H:%M:%S ", time.localtime(line.wall)), style="dim")
    text.append(f"{KIND_MARK.get(line.kind, line.kind[:3].upper())} ", style="bold")
    text.append(line.text, style=style)
    return text


class EventLog(RichLog):
    """Appends the operator's new messages at each refresh."""

    def __init__(self, *, max_lines: int = 1000, id: str | None = None) -> None:
        super().__init__(max_lines=max_lines, wrap=True, min_width=20, id=id)
        self._seen = 0

    def pull(self, operator: Operator) -> None:
        """Write the lines added since the last pull."""
        self._seen, lines = operator.messages_since(self._seen)
        for line in lines:
            self.write(line_text(line))
