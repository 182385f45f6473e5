"""The live per-sensor view of the stream: rates, packet counts, losses, battery."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from rich.table import Table

from hmi.io.protocol import SAMPLE_RATE_HZ
from hmi.io.samples import StreamBatch, StreamCounters

SILENT_AFTER_S = 0.5


@dataclass(frozen=True)
class SensorRow:
    """One sensor's line in the stream view: its radio slot, packet rate and counters."""

    sensor_id: int
    channel: int
    slot: int
    rate_hz: float
    packets_ok: int
    packets_lost: int
    packets_corrupt: int
    loss_pct: float
    battery_v: float
    gyro_counts: tuple[int, int, int] | None
    silent_s: float


class StreamMonitor:
    """Keeps what the view shows; :meth:`update` with every batch, read :meth:`rows`."""

    def __init__(self, window_s: float = 2.0):
        self._window_s = window_s
        self._arrivals: dict[int, deque] = {}
        self._last_gyro: dict[int, tuple[int, int, int]] = {}
        self.link = "waiting"
        self.gaps_seen = 0
        self.samples_seen = 0

    def update(self, batch: StreamBatch, now_s: float) -> None:
        for block in batch.blocks:
            q = self._arrivals.setdefault(block.sensor_id, deque())
            q.append((now_s, len(block)))
            self._last_gyro[block.sensor_id] = tuple(int(v) for v in block.gyro_counts[-1])
        for link in batch.links:
            self.link = link.kind
        if batch.blocks and self.link == "waiting":  # a source without a link (sim:, replay:)
            self.link = "receiving"
        self.samples_seen += sum(len(b) for b in batch.blocks)
        self.gaps_seen += len(batch.gaps)
        for q in self._arrivals.values():
            while q and q[0][0] < now_s - self._window_s:
                q.popleft()

    def rows(self, counters: StreamCounters, now_s: float) -> list[SensorRow]:
        out = []
        for sid, c in sorted(counters.sensors.items()):
            q = self._arrivals.get(sid, ())
            n = sum(k for t, k in q if t >= now_s - self._window_s)
            total = c.packets_ok + c.packets_lost + c.packets_corrupt
            out.append(SensorRow(
                sensor_id=sid, channel=c.channel, slot=c.slot, rate_hz=n / self._window_s,
                packets_ok=c.packets_ok, packets_lost=c.packets_lost,
                packets_corrupt=c.packets_corrupt,
                loss_pct=100.0 * (c.packets_lost + c.packets_corrupt) / total if total else 0.0,
                battery_v=c.battery_v, gyro_counts=self._last_gyro.get(sid),
                silent_s=max(0.0, now_s - c.last_host_t_s),
            ))
        return out

    def table(self, counters: StreamCounters, now_s: float, title: str) -> Table:
        table = Table(title=title, caption=self.caption(counters), expand=False)
        for name, justify in (("WISP", "right"), ("ch/slot", "center"), ("rate Hz", "right"),
                              ("packets", "right"), ("lost", "right"), ("corrupt", "right"),
                              ("loss %", "right"), ("battery V", "right"),
                              ("gyro counts x y z", "right"), ("state", "left")):
            table.add_column(name, justify=justify)
        for r in self.rows(counters, now_s):
            state = "[red]silent[/red]" if r.silent_s > SILENT_AFTER_S else "[green]ok[/green]"
            if r.battery_v < 3.45:
                state += " [yellow]low battery[/yellow]"
            gyro = " ".join(f"{v:4d}" for v in r.gyro_counts) if r.gyro_counts else "-"
            table.add_row(str(r.sensor_id), f"{r.channel}/{r.slot}", f"{r.rate_hz:.1f}",
                          str(r.packets_ok), str(r.packets_lost), str(r.packets_corrupt),
                          f"{r.loss_pct:.1f}", f"{r.battery_v:.2f}", gyro, state)
        return table

    def caption(self, counters: StreamCounters) -> str:
        return (f"link {self.link} - {counters.bytes_in} bytes in, {counters.bytes_discarded} "
                f"discarded, {counters.frames_corrupt} damaged frames rejected - "
                f"{len(counters.sensors)} {_what(counters)} at {SAMPLE_RATE_HZ:.0f} Hz expected")

    def totals(self, counters: StreamCounters) -> str:
        """The whole session in one line (the end of a record or a replay): samples and
        packets, without the moving rates."""
        ok, lost, corrupt = _packets(counters)
        return (f"{self.samples_seen} samples from {len(counters.sensors)} {_what(counters)}; packets ok {ok}, "
                f"lost {lost}, corrupt {corrupt}; {self.gaps_seen} gaps; bytes discarded "
                f"{counters.bytes_discarded}")

    def summary(self, counters: StreamCounters, now_s: float) -> str:
        rows = self.rows(counters, now_s)
        ok, lost, corrupt = _packets(counters)
        rate = sum(r.rate_hz for r in rows)
        return (f"{len(rows)} {_what(counters)}, {rate:.0f} samples/s, packets ok {ok}, lost {lost}, "
                f"corrupt {corrupt}, bytes discarded {counters.bytes_discarded}, "
                f"link {self.link}")


def _packets(counters: StreamCounters) -> tuple[int, int, int]:
    """Packets ok, lost and corrupt over every sensor."""
    sensors = counters.sensors.values()
    return (sum(c.packets_ok for c in sensors), sum(c.packets_lost for c in sensors),
            sum(c.packets_corrupt for c in sensors))


def _what(counters: StreamCounters) -> str:
    """WISPs (they have a radio channel), else sensors (a game controller)."""
    return "WISPs" if all(c.channel >= 0 for c in counters.sensors.values()) else "sensors"
