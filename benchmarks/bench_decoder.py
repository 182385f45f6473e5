"""Decoder throughput and latency, side by side with the naive reader, in one run.

    .venv/bin/python benchmarks/bench_decoder.py [--seconds 60] [--repeats 5]

1. Decode only (bytes in memory -> samples), one core: packets/s of StreamDecoder fed in
   4096-byte chunks (a bulk read) and in single frames, against the naive per-frame decode.
2. Through a pseudo-terminal: a writer process pushes a 15-WISP capture as fast as the pty
   takes it; our reader (SerialReader worker + decoder) and the naive reader (one pyserial
   read per frame) each read all of it. Packets/s.
3. Latency at the full system's load (300 packets/s): a writer process sends one frame
   every 1/300 s and notes when; each reader notes when the frame's samples come out.
   Median and p99 from bytes written to samples out.
Targets (issue 2): >= 200,000 packets/s on one core; median latency <= 0.2 ms.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import tty

import numpy as np
import serial

sys.path.insert(0, os.path.dirname(__file__))
import naive_reader  # noqa: E402

from hmi.io.decoder import StreamDecoder  # noqa: E402
from hmi.io.protocol import SENSOR_FRAME_LEN  # noqa: E402
from hmi.io.serial_port import SerialReader  # noqa: E402
from hmi.simulator.system import SimulationSettings, WispSystem  # noqa: E402

WRITER = r"""
import os, sys, time
fd, path, paced = int(sys.argv[1]), sys.argv[2], float(sys.argv[3])
data = open(path, "rb").read()
os.set_blocking(fd, True)
sys.stdout.write("ready\n"); sys.stdout.flush()
sys.stdin.readline()
times = []
if paced > 0:
    n = len(data) // 42
    t0 = time.monotonic()
    for i in range(n):
        due = t0 + i / paced
        ahead = due - time.monotonic() - 0.0005
        if ahead > 0:
            time.sleep(ahead)  # sleep most of the wait, spin the last half millisecond
        while time.monotonic() < due:
            pass
        times.append(time.monotonic())
        os.write(fd, data[i * 42:(i + 1) * 42])
else:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view[:65536]):]
sys.stdout.write(" ".join(repr(t) for t in times) + "\n"); sys.stdout.flush()
time.sleep(1.0)
"""


def capture(seconds: float) -> bytes:
    system = WispSystem(SimulationSettings(n_wisps=15, seed=1))
    return b"".join(system.step(20).data for _ in range(int(seconds)))


def bench_decode_only(data: bytes, repeats: int) -> dict:
    n_packets = len(data) // SENSOR_FRAME_LEN
    out = {}
    for name, chunk in (("ours, 4096-byte reads", 4096), ("ours, one frame per read", 42)):
        best = float("inf")
        for _ in range(repeats):
            decoder = StreamDecoder()
            t = time.perf_counter()
            for i in range(0, len(data), chunk):
                decoder.feed(data[i:i + chunk], 0.0)
            best = min(best, time.perf_counter() - t)
        out[name] = n_packets / best
    best = float("inf")
    for _ in range(max(1, repeats // 2)):
        t = time.perf_counter()
        assert naive_reader.decode_bytes(data) == n_packets
        best = min(best, time.perf_counter() - t)
    out["naive per-frame decode"] = n_packets / best
    return out


class PtyWriter:
    """A pseudo-terminal whose master side belongs to a writer process."""

    def __init__(self, path: str, paced_hz: float):
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.device = os.ttyname(slave)
        os.close(slave)
        self.proc = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(self.master), path, str(paced_hz)],
            pass_fds=(self.master,), stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == "ready"

    def go(self) -> None:
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()

    def write_times(self) -> list[float]:
        line = self.proc.stdout.readline().split()
        return [float(x) for x in line]

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait()
        os.close(self.master)


def ours_read(device: str, n_packets: int, writer: PtyWriter, stamp: dict | None):
    """Our reader: the worker reads in bulk and decodes; the consumer thread takes batches.
    ``stamp`` gets, per packet, when the decoder gave its samples ('decoded', in the worker)
    and when the consumer thread had them ('delivered')."""
    decoder = StreamDecoder()

    def on_chunk(chunk):
        batch = decoder.feed(chunk.data, chunk.host_t_s)
        if stamp is not None:
            now = time.monotonic()
            stamp["decoded"].extend([now] * (batch.n_samples // 2))
        return batch

    reader = SerialReader(device, on_chunk=on_chunk)
    reader.open()
    reader.get(0.2)  # the 'connected' event
    writer.go()
    got = 0
    t0 = time.perf_counter()
    while got < n_packets:
        items = reader.get(1.0)
        if not items:
            break
        now = time.monotonic()
        for batch in items:
            k = batch.n_samples // 2
            got += k
            if stamp is not None:
                stamp["delivered"].extend([now] * k)
    elapsed = time.perf_counter() - t0
    reader.close()
    return got, elapsed


def naive_read(device: str, n_packets: int, writer: PtyWriter, stamp: dict | None):
    port = serial.Serial(device, 460800, timeout=1.0)
    writer.go()
    t0 = time.perf_counter()

    def on_packet(_packet):
        if stamp is not None:
            stamp["decoded"].append(time.monotonic())

    got = naive_reader.read_frames(port, n_packets, on_packet)
    elapsed = time.perf_counter() - t0
    port.close()
    return got, elapsed


def bench_pty(path: str, n_packets: int) -> dict:
    out = {}
    for name, reader in (("ours", ours_read), ("naive", naive_read)):
        writer = PtyWriter(path, 0.0)
        try:
            got, elapsed = reader(writer.device, n_packets, writer, None)
        finally:
            writer.close()
        out[name] = (got, n_packets / elapsed if got == n_packets else float("nan"))
    return out


def bench_latency(path: str, n_packets: int) -> dict:
    out = {}
    for name, reader in (("ours", ours_read), ("naive", naive_read)):
        writer = PtyWriter(path, 300.0)
        stamps: dict = {"decoded": [], "delivered": []}
        try:
            got, _ = reader(writer.device, n_packets, writer, stamps)
            written = np.array(writer.write_times())
        finally:
            writer.close()
        for stage, times in stamps.items():
            if times:  # packets come out in frame order in both readers
                k = min(len(times), len(written))
                lat = (np.array(times[:k]) - written[:k]) * 1e3
                out[f"{name}, {stage}"] = (got, float(np.median(lat)), float(np.percentile(lat, 99)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=60.0, help="capture length")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--latency-seconds", type=float, default=10.0)
    args = parser.parse_args()

    data = capture(args.seconds)
    n = len(data) // SENSOR_FRAME_LEN
    print(f"capture: 15 WISPs, {args.seconds:.0f} s, {n} packets, {len(data)} bytes")

    print("\n1. decode only, one core (best of repeats)")
    rates = bench_decode_only(data, args.repeats)
    naive = rates["naive per-frame decode"]
    for name, rate in rates.items():
        print(f"   {name:28s} {rate:12,.0f} packets/s   {rate / naive:5.1f} x naive")

    folder = os.environ.get("TMPDIR", "/tmp")
    path = os.path.join(folder, f"wisp-bench-{os.getpid()}.bin")
    with open(path, "wb") as f:
        f.write(data)
    try:
        print("\n2. through a pseudo-terminal, writer as fast as the pty takes it")
        pty_rates = bench_pty(path, n)
        for name, (got, rate) in pty_rates.items():
            print(f"   {name:28s} {rate:12,.0f} packets/s   ({got}/{n} packets)")
        print(f"   ratio ours / naive: {pty_rates['ours'][1] / pty_rates['naive'][1]:.1f}")

        n_lat = int(args.latency_seconds * 300)
        with open(path, "wb") as f:
            f.write(data[:n_lat * SENSOR_FRAME_LEN])
        print(f"\n3. latency, bytes written -> samples out, 300 packets/s for "
              f"{args.latency_seconds:.0f} s")
        lat = bench_latency(path, n_lat)
        for name, (got, p50, p99) in lat.items():
            print(f"   {name:28s} median {p50:6.3f} ms   p99 {p99:6.3f} ms   ({got} packets)")
        ours, naive = lat["ours, decoded"], lat["naive, decoded"]
        print(f"   ratio ours / naive (decoded): median {ours[1] / naive[1]:.2f}, "
              f"p99 {ours[2] / naive[2]:.2f}")
    finally:
        os.unlink(path)


if __name__ == "__main__":
    main()
