"""What is plugged in: serial ports and HID devices, with what each offers and, when one is
there but cannot be read, what to do (``hmi devices``; docs/sensors.md).

The device kinds are one closed list (:data:`DEVICE_KINDS`), used wherever a device is
named. Vendor and product ids are the Linux kernel's (``drivers/hid/hid-ids.h``: Sony
0x054c with the DualShock 4's 0x05c4 and 0x09cc and the DualSense's 0x0ce6 and 0x0df2 (Edge);
Nintendo 0x057e with the Joy-Con L 0x2006, R 0x2007 and the Pro Controller 0x2009). USB or
Bluetooth comes from hidapi's ``bus_type`` (hidapi 0.13 on), else from the interface number,
which hidapi leaves at -1 for Bluetooth devices.

HID devices are listed through ``hidapi`` (the ``hidapi`` wheel bundles its library); serial
ports through pyserial. Each line says the source URL that reads it (``hid:KIND?serial=...``,
the port for a base station, ``mcu:PORT`` for a microcontroller board).
"""

from __future__ import annotations

import os
import sys
from dataclasses import asdict, dataclass

from hmi.errors import SourceError

SONY, NINTENDO = 0x054C, 0x057E
DEVICE_KINDS = ("dualshock4-usb", "dualshock4-bt", "dualsense-usb", "dualsense-bt",
                "joycon-l", "joycon-r", "procontroller-usb", "procontroller-bt")
_PRODUCTS = {  # (vendor, product) -> (family, what it offers)
    (SONY, 0x05C4): ("dualshock4", "accelerometer, gyroscope"),
    (SONY, 0x09CC): ("dualshock4", "accelerometer, gyroscope"),
    (SONY, 0x0CE6): ("dualsense", "accelerometer, gyroscope"),
    (SONY, 0x0DF2): ("dualsense", "accelerometer, gyroscope"),
    (NINTENDO, 0x2006): ("joycon-l", "accelerometer, gyroscope"),
    (NINTENDO, 0x2007): ("joycon-r", "accelerometer, gyroscope"),
    (NINTENDO, 0x2009): ("procontroller", "accelerometer, gyroscope"),
}
_BUS_USB, _BUS_BLUETOOTH = 1, 2
UDEV_RULES = {
    SONY: 'KERNEL=="hidraw*", ATTRS{idVendor}=="054c", MODE="0660", TAG+="uaccess"',
    NINTENDO: 'KERNEL=="hidraw*", ATTRS{idVendor}=="057e", MODE="0660", TAG+="uaccess"',
}
UDEV_FILE = "/etc/udev/rules.d/70-wisp-hmi.rules"


@dataclass(frozen=True)
class Device:
    """One thing that is plugged in."""

    kind: str
    """A DEVICE_KINDS entry, or "serial" for a serial port."""
    path: str
    description: str
    offers: str
    readable: bool
    advice: str
    """What to do before it can be used ("" when nothing)."""
    vendor_product: str = ""
    serial_number: str = ""

    def line(self) -> str:
        ids = f" [{self.vendor_product}]" if self.vendor_product else ""
        state = "usable" if self.readable and not self.advice else self.advice
        return f"{self.kind:18s} {self.path}{ids}  {self.description}: {self.offers}; {state}"


def kind_of(vendor: int, product: int, bus_type: int | None, interface: int | None
            ) -> tuple[str, str] | None:
    """The device kind and what it offers, for a known vendor and product id."""
    known = _PRODUCTS.get((vendor, product))
    if known is None:
        return None
    family, offers = known
    if family.startswith("joycon"):
        return family, offers  # Bluetooth only (the charging grip is a device of its own)
    bluetooth = bus_type == _BUS_BLUETOOTH if bus_type else interface == -1
    return f"{family}-{'bt' if bluetooth else 'usb'}", offers


def _can_open(path: str) -> bool:
    return os.access(path, os.R_OK | os.W_OK)


def hid_devices(enumerate_hid=None, can_open=_can_open) -> list[Device]:
    """The known controllers among the HID devices (one entry per device, not per
    interface)."""
    if enumerate_hid is None:
        try:
            import hid
        except ImportError as exc:
            raise SourceError(f"the hidapi library cannot be loaded ({exc}): reinstall wisp-hmi "
                              "(pip install hidapi)") from None
        enumerate_hid = hid.enumerate
    out, seen = [], set()
    for info in enumerate_hid():
        kind = kind_of(info.get("vendor_id", 0), info.get("product_id", 0), info.get("bus_type"),
                       info.get("interface_number"))
        raw_path = info.get("path", b"")
        path = raw_path.decode(errors="replace") if isinstance(raw_path, bytes) else str(raw_path)
        if kind is None or path in seen:
            continue
        seen.add(path)
        name, offers = kind
        readable = can_open(path) if path.startswith("/dev/") else True
        advice = ""
        if not readable:
            advice = (f"no permission to open {path}: as root, write the line "
                      f"'{UDEV_RULES[info['vendor_id']]}' into {UDEV_FILE}, run 'udevadm control "
                      "--reload-rules && udevadm trigger', then plug the controller in again")
        product = info.get("product_string") or name
        out.append(Device(
            kind=name, path=path,
            description=f"{product} (--source hid:{name}" + (f"?serial={info['serial_number']}"
                                                             if info.get("serial_number") else "") + ")",
            offers=offers, readable=readable, advice=advice,
            vendor_product=f"{info['vendor_id']:04x}:{info['product_id']:04x}",
            serial_number=info.get("serial_number") or ""))
    return out


def serial_devices(comports=None, can_open=_can_open) -> list[Device]:
    """The serial ports: a WISP base station, or a microcontroller IMU."""
    if comports is None:
        from serial.tools import list_ports

        comports = list_ports.comports
    out = []
    for port in comports():
        readable = can_open(port.device) if port.device.startswith("/dev/") else True
        advice = ""
        if not readable:
            advice = (f"no permission to open {port.device}: add yourself to its group "
                      "(sudo usermod -aG dialout $USER on Debian and Ubuntu), then log in again"
                      if sys.platform.startswith("linux") else
                      f"no permission to open {port.device}: ask the computer's administrator")
        vp = (f"{port.vid:04x}:{port.pid:04x}" if getattr(port, "vid", None) is not None
              and getattr(port, "pid", None) is not None else "")
        out.append(Device(kind="serial", path=port.device, description=port.description or "",
                          offers=f"a WISP base station (--source {port.device}), or a "
                          f"microcontroller IMU (--source mcu:{port.device})", readable=readable,
                          advice=advice, vendor_product=vp,
                          serial_number=getattr(port, "serial_number", None) or ""))
    return out


def as_dicts(devices: list[Device]) -> list[dict]:
    """The list as plain dicts (``hmi devices --json``)."""
    return [asdict(d) for d in devices]
