"""The base station's serial port: one reader worker, bulk reads, automatic reconnection.

The worker thread is the input edge: it waits for bytes, reads all that are there in one
call, stamps them with the host clock and passes them to a pure decoding function, then
hands the resulting batches to the caller's thread through a queue. Decoding right at the
read keeps bytes-to-samples latency to the decoder's own cost; everything downstream runs
in the caller's thread. Any pyserial URL works: a device path (/dev/ttyUSB0, COM3, a
/dev/serial/by-id/ link), ``socket://``, ``rfc2217://``, ``loop://``.
"""

from __future__ import annotations

import errno
import os
import queue
import select
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from hmi.errors import SourceError
from hmi.io.protocol import USB_BAUD
from hmi.io.samples import LinkEvent


@dataclass(frozen=True)
class RawChunk:
    """Bytes as read from the port, with the host monotonic time of the read."""

    data: bytes
    host_t_s: float


def _identity(chunk: RawChunk):
    return chunk


def open_error_message(url: str, exc: Exception) -> str:
    """One line that says what to do about a port that will not open."""
    code = getattr(exc, "errno", None)
    text = str(exc)
    if code == errno.ENOENT or "No such file" in text:
        return (f"no serial port at {url}: plug in the base station and check the path "
                "(`hmi ports` lists the ports), or run `hmi simulate` for a simulated one")
    if code in (errno.EACCES, errno.EPERM) or "Permission denied" in text:
        return (f"no permission for {url}: add your user to the dialout group "
                "(sudo usermod -aG dialout $USER), then log in again")
    if code in (errno.EBUSY, errno.EAGAIN) or "busy" in text.lower():
        return (f"{url} is in use by another program: close it (`fuser {url}` names it), "
                "then try again")
    return f"cannot open {url} ({text}): check the path or URL and that the base station is on"


def open_port(url: str, baudrate: int = USB_BAUD, read_timeout_s: float = 0.05) -> serial.SerialBase:
    """Open a port by path or pyserial URL, or raise SourceError with what to do."""
    try:
        return serial.serial_for_url(url, baudrate=baudrate, timeout=read_timeout_s,
                                     exclusive=True if "://" not in url else None)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise SourceError(open_error_message(url, exc)) from None


class SerialReader:
    """Reads a port in a worker thread; survives the port vanishing and coming back.

    Items come out of :meth:`get` in order: ``on_chunk(RawChunk)`` of every read (the chunk
    itself by default) and :class:`LinkEvent` for 'connected' / 'disconnected'. A
    'connected' after a 'disconnected' first calls ``on_reconnect``."""

    def __init__(self, url: str, *, baudrate: int = USB_BAUD, retry_every_s: float = 0.1,
                 clock: Callable[[], float] = time.monotonic,
                 on_chunk: Callable[[RawChunk], object] = _identity,
                 on_reconnect: Callable[[], None] = lambda: None):
        self.url = url
        self._on_chunk = on_chunk
        self._on_reconnect = on_reconnect
        self._baudrate = baudrate
        self._retry_every_s = retry_every_s
        self._clock = clock
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._port = None

    def open(self) -> None:
        """Open the port now (so that a wrong path fails here, clearly), then start reading."""
        self._port = open_port(self.url, self._baudrate)
        self._queue.put(LinkEvent("connected", self._clock(), self.url))
        self._thread = threading.Thread(target=self._run, name="wisp-serial-reader", daemon=True)
        self._thread.start()

    def get(self, timeout_s: float) -> list:
        """Wait up to timeout_s for the first item, then take all that are waiting."""
        try:
            items = [self._queue.get(timeout=timeout_s)]
        except queue.Empty:
            return []
        while True:
            try:
                items.append(self._queue.get_nowait())
            except queue.Empty:
                return items

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._port is not None:
            self._port.close()
            self._port = None

    def _run(self) -> None:
        port = self._port
        while not self._stop.is_set():
            if port is None:
                try:
                    port = open_port(self.url, self._baudrate)
                except SourceError:  # still unplugged: try again shortly
                    self._stop.wait(self._retry_every_s)
                    continue
                self._port = port
                self._on_reconnect()
                self._queue.put(LinkEvent("connected", self._clock(), self.url))
            try:
                data = _read_available(port)
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                # TypeError/AttributeError: pyserial's handle was closed under it
                if self._stop.is_set():
                    break
                self._queue.put(LinkEvent("disconnected", self._clock(), str(exc)))
                try:
                    port.close()
                except (serial.SerialException, OSError):
                    pass
                port = self._port = None
                continue
            if data:
                self._queue.put(self._on_chunk(RawChunk(bytes(data), self._clock())))


def _read_available(port) -> bytes:
    """Wait up to the port's timeout for bytes, then take every byte that is there."""
    try:
        fd = port.fileno()
    except (AttributeError, NotImplementedError, serial.SerialException):
        fd = None
    if fd is not None:
        ready, _, _ = select.select([fd], [], [], port.timeout)
        if not ready:
            return b""
        # pyserial's own read() costs tens of microseconds of bookkeeping per call; the
        # port is open and configured, so read its descriptor directly
        data = os.read(fd, 65536)
        if not data:  # readable with nothing to read: the device went away
            raise serial.SerialException("the port reports data but has none: disconnected")
        return data
    data = port.read(port.in_waiting or 1)
    waiting = port.in_waiting if data else 0
    return data + port.read(waiting) if waiting else data
