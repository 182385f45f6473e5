"""Talking to a game controller through hidapi: finding it, opening it, and what each family needs
before it sends motion data (docs/sensors.md).

- PlayStation: the factory calibration is read as a feature report (DualShock 4 0x02 over USB,
  0x05 over Bluetooth; DualSense 0x05). Over Bluetooth that read is also what switches the
  controller from its reduced report into the full one with motion data (0x11, 0x31) — a switch
  the controller keeps until it disconnects: other programs then see full reports too, and a
  reconnect (or a power cycle) is what brings the reduced report back.
- Switch (dekuNukem's Nintendo_Switch_Reverse_Engineering, ``bluetooth_hid_notes.md``,
  ``USB-HID-Notes.md``, ``bluetooth_hid_subcommands_notes.md``; the kernel's
  ``hid-nintendo.c``): over USB the handshake first (output 0x80 with 0x02, 0x03, 0x02, then
  0x04: no USB timeout); subcommands go in output report 0x01 (a packet counter, 8 bytes of
  neutral rumble, the subcommand and its arguments) and are answered in input report 0x21 (the
  acknowledgement at byte 13, the subcommand at 14, its data from 15): 0x10 reads the SPI flash
  (address u32, length u8; the data from byte 20), 0x40 0x01 switches the IMU on, 0x03 0x30 sets
  the full report 0x30.

``api`` is anything with hidapi's two entry points, ``enumerate()`` and ``device()`` (the
``hid`` module of the ``hidapi`` wheel, or the simulator's controller at the same boundary).
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass

from hmi.errors import SourceError
from hmi.io import hid_reports
from hmi.io.device_info import DeviceInfo
from hmi.io.devices import DEVICE_KINDS, UDEV_FILE, UDEV_RULES, kind_of

_READ_BYTES = 128
_RUMBLE_NEUTRAL = bytes((0x00, 0x01, 0x40, 0x40, 0x00, 0x01, 0x40, 0x40))
_SUBCOMMAND_REPLY, _USB_REPLY = 0x21, 0x81
_REPLY_WAIT_S, _TRIES = 0.5, 3
FEATURE_BYTES = 41


def load_hidapi():
    """The ``hid`` module of the hidapi wheel, or a one-line error."""
    try:
        import hid
    except ImportError as exc:
        raise SourceError(f"the hidapi library cannot be loaded ({exc}): reinstall wisp-hmi "
                          "(pip install hidapi)") from None
    return hid


@dataclass(frozen=True)
class Target:
    """Which controller a ``hid:`` URL means: a kind, a vendor:product id, a serial, or the
    first supported one."""

    kind: str = ""
    vendor_product: tuple[int, int] | None = None
    serial: str = ""

    @classmethod
    def parse(cls, spec: str, serial: str, url: str) -> "Target":
        spec = spec.strip("/")
        if not spec:
            return cls(serial=serial)
        if spec in DEVICE_KINDS:
            return cls(kind=spec, serial=serial)
        parts = spec.split(":")
        if len(parts) == 2:
            try:
                return cls(vendor_product=(int(parts[0], 16), int(parts[1], 16)), serial=serial)
            except ValueError:
                pass
        raise SourceError(f"{url}: name a controller by kind ({', '.join(DEVICE_KINDS)}), by "
                          "vendor:product in hex (054c:0ce6) or by ?serial=, or leave it out "
                          "for the first one connected")

    def matches(self, info: dict, kind: str) -> bool:
        if self.kind and kind != self.kind:
            return False
        if self.vendor_product and (info.get("vendor_id"), info.get("product_id")) != self.vendor_product:
            return False
        return not self.serial or (info.get("serial_number") or "") == self.serial

    def describe(self) -> str:
        what = self.kind or (f"{self.vendor_product[0]:04x}:{self.vendor_product[1]:04x}"
                             if self.vendor_product else "supported controller")
        return what + (f" with serial {self.serial}" if self.serial else "")


def find(api, target: Target) -> tuple[dict, str]:
    """The first connected controller the target names: (hidapi's info dict, its kind)."""
    found = []
    for info in api.enumerate():
        known = kind_of(info.get("vendor_id", 0), info.get("product_id", 0), info.get("bus_type"),
                        info.get("interface_number"))
        if known is not None:
            found.append(known[0])
            if target.matches(info, known[0]):
                return info, known[0]
    seen = f"connected: {', '.join(sorted(set(found)))}" if found else "no supported controller is connected"
    raise SourceError(f"no {target.describe()} found ({seen}; supported: {', '.join(DEVICE_KINDS)}): "
                      "plug it in or pair it, and `hmi devices` lists what is there")


class Controller:
    """One opened controller: :meth:`open` starts it (calibration, the switch into full reports,
    the Switch's IMU), :meth:`read` gives its input reports."""

    def __init__(self, api, info: dict, kind: str, clock=time.monotonic):
        self.api, self.info, self.kind = api, info, kind
        self._clock = clock
        self.switch = kind in hid_reports.SWITCH_KINDS
        self._dev = None
        self._counter = 0
        self.early: list[tuple[float, bytes]] = []
        """Input reports with motion data that arrived while waiting for a reply."""

    @property
    def path(self) -> str:
        raw = self.info.get("path", b"")
        return raw.decode(errors="replace") if isinstance(raw, bytes) else str(raw)

    def open(self) -> DeviceInfo:
        dev = self.api.device()
        try:
            dev.open_path(self.info["path"])
        except OSError as exc:
            raise SourceError(self._open_advice(exc)) from None
        self._dev = dev
        try:
            return self._start()
        except OSError as exc:
            self.close()
            raise SourceError(f"the {self.kind} at {self.path} stopped answering while starting "
                              f"({exc}): plug it in again, or pair it again") from None

    def _open_advice(self, exc: OSError) -> str:
        vendor = self.info.get("vendor_id", 0)
        rule = UDEV_RULES.get(vendor, "")
        return (f"cannot open the {self.kind} at {self.path} ({exc}): on Linux, as root write the "
                f"line '{rule}' into {UDEV_FILE}, run 'udevadm control --reload-rules && udevadm "
                "trigger', then plug it in again; elsewhere close other programs that hold it")

    def _start(self) -> DeviceInfo:
        serial = self.info.get("serial_number") or ""
        product = self.info.get("product_string") or self.kind
        if not self.switch:
            want = hid_reports.CALIBRATION_FEATURE[self.kind]
            reply = bytes(self._dev.get_feature_report(want, FEATURE_BYTES))
            # an all-zero or short reply (clones) falls back to the nominal scale, as the driver does
            cal = (hid_reports.calibration(self.kind, reply) if len(reply) >= 35 and reply[0] == want
                   else hid_reports.nominal(f"the controller answered feature 0x{want:02x} with "
                                            f"{len(reply)} bytes"))
            return DeviceInfo(self.kind, serial, product, cal, {"feature": reply.hex()})
        if self.kind == "procontroller-usb":
            for command in (0x02, 0x03, 0x02):
                self._usb_command(command, wait=True)
            self._usb_command(0x04, wait=False)
        spi = {}
        for address, length in ((hid_reports.SPI_USER_IMU, 26), (hid_reports.SPI_FACTORY_IMU, 24)):
            reply = self._subcommand(0x10, struct.pack("<IB", address, length))
            spi[address] = reply[20:20 + length]
        self._subcommand(0x40, b"\x01")  # the IMU on
        self._subcommand(0x03, b"\x30")  # full reports with three IMU frames
        return DeviceInfo(self.kind, serial, product, hid_reports.switch_calibration(spi),
                          {"spi": {f"{a:04x}": d.hex() for a, d in spi.items()}})

    def _usb_command(self, command: int, *, wait: bool) -> None:
        self._dev.write(bytes((0x80, command)))
        if wait:
            self._wait_for(lambda r: len(r) >= 2 and r[0] == _USB_REPLY and r[1] == command,
                           f"the USB handshake step 0x{command:02x}")

    def _subcommand(self, command: int, args: bytes) -> bytes:
        for _ in range(_TRIES):
            packet = bytes((0x01, self._counter & 0x0F)) + _RUMBLE_NEUTRAL + bytes((command,)) + args
            self._counter += 1
            self._dev.write(packet)
            reply = self._wait_for(lambda r: len(r) >= 15 and r[0] == _SUBCOMMAND_REPLY
                                   and r[14] == command, None)
            if reply is not None:
                return reply
        raise SourceError(f"the {self.kind} did not answer subcommand 0x{command:02x} {_TRIES} "
                          "times: pair it again (hold the sync button), or plug it in again")

    def _wait_for(self, wanted, what: str | None) -> bytes | None:
        deadline = self._clock() + _REPLY_WAIT_S
        while self._clock() < deadline:
            report = bytes(self._dev.read(_READ_BYTES, 50))
            if report and wanted(report):
                return report
            if report and report[0] == hid_reports.SWITCH_REPORT:
                self.early.append((self._clock(), report))
        if what is not None:
            raise SourceError(f"the {self.kind} did not answer {what}: plug it in again")
        return None

    def read(self, timeout_ms: int) -> bytes:
        """One input report (b"" when none came within timeout_ms); OSError when it is gone."""
        data = self._dev.read(_READ_BYTES, timeout_ms)
        return bytes(data) if data else b""

    def close(self) -> None:
        if self._dev is not None:
            try:
                self._dev.close()
            except OSError:
                pass
            self._dev = None

