"""The status bar, always visible: link, vehicle and what it flies, GPS, battery, setpoint
stream, flight time; "TYPING" while a text field has the keys. It turns red (class `lost`)
when the link is lost or there is no vehicle."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from groundstation.console.api import OperatorState
from groundstation.link.vehicle_link import LinkState
from groundstation.tui.format import GPS_FIX, clock, mode_text, num


class StatusBar(Static):
    """Two lines of the vehicle's vital signs."""

    def show(self, st: OperatorState, typing: bool = False) -> None:
        """Draw a state; `typing`: a text field has the keys (Esc gives them back)."""
        tel = st.telemetry
        line1 = Text()
        if typing:
            line1.append(" TYPING: Esc for keys ", style="bold reverse")
            line1.append(" ")
        lost = not st.connected or st.link is None or st.link.state != LinkState.CONNECTED
        if not st.connected or st.link is None:
            line1.append(" LINK  not connected ", style="bold reverse")
        elif lost:
            line1.append(f" LINK LOST {st.link.silence:4.1f} s ", style="bold reverse")
        else:
            rtt = f"{st.link.rtt_ms:.1f} ms" if st.link.rtt_ms == st.link.rtt_ms else "lockstep"
            line1.append(f" LINK ok  loss {st.link.loss:4.1%}  {rtt} ", style="bold")
        self.set_class(lost, "lost")
        line1.append("  ")
        if st.connected:
            armed = "ARMED" if tel.armed else "disarmed"
            line1.append(mode_text(tel), style="bold")
            line1.append("  ")
            line1.append(
                f" {armed} " if tel.armed else armed, style="bold reverse" if tel.armed else ""
            )
            line1.append(f"  {tel.landed.label}")
            # on line 1, seen at 80 columns too: what the vehicle is flying
            if st.mission:
                phase = st.mission_phase.value if st.mission_phase else ""
                line1.append(f"  MISSION {st.mission} {phase}", style="bold")
            elif st.trajectory:
                line1.append(f"  {st.trajectory}{' (paused)' if st.paused else ''}", style="bold")
            line1.append(f"  sys {tel.sysid}")
        line2 = Text()
        if st.connected:
            line2.append(f" GPS {GPS_FIX.get(tel.gps_fix, '?')} {tel.satellites} sats")
            line2.append(
                f"   BAT {num(tel.battery_voltage, '4.1f')} V "
                f"{num(tel.battery_remaining * 100, '3.0f')} %"
            )
            s = st.stream
            if st.streaming and s is not None:
                line2.append(
                    f"   SP {s.sent} sent, p99 late {s.lateness_p99 * 1e3:4.1f} ms", style="bold"
                )
            else:
                line2.append("   SP idle")
            line2.append(f"   T+{clock(st.flight_time)}")
        self.update(Text("\n").join([line1, line2]))  # each row cut at the edge (app.tcss)
