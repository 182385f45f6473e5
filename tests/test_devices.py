"""hmi devices: serial ports and known controllers, faked at the OS boundary only (hidapi's
enumerate, pyserial's port list, the permission check)."""

from __future__ import annotations

import json
import os
from types import SimpleNamespace

import hid
import pytest
from serial.tools import list_ports

from hmi.cli import main
from hmi.io.devices import DEVICE_KINDS, kind_of

HID = [  # as hidapi's enumerate returns them
    {"path": b"/dev/hidraw3", "vendor_id": 0x054C, "product_id": 0x09CC, "serial_number": "a1",
     "interface_number": 3, "bus_type": 1, "product_string": "Wireless Controller"},
    {"path": b"/dev/hidraw4", "vendor_id": 0x054C, "product_id": 0x0CE6, "serial_number": "b2",
     "interface_number": -1, "bus_type": 2, "product_string": "DualSense Wireless Controller"},
    {"path": b"/dev/hidraw5", "vendor_id": 0x057E, "product_id": 0x2007, "serial_number": "c3",
     "interface_number": -1, "product_string": "Joy-Con (R)"},
    {"path": b"/dev/hidraw6", "vendor_id": 0x046D, "product_id": 0xC52B, "serial_number": "",
     "interface_number": 2, "bus_type": 1, "product_string": "a mouse receiver"},
]


@pytest.fixture
def plugged(monkeypatch):
    monkeypatch.setattr(hid, "enumerate", lambda *a: [dict(d) for d in HID])
    ports = [SimpleNamespace(device="/dev/ttyUSB0", description="CP2102 USB to UART", vid=0x10C4,
                             pid=0xEA60, serial_number="0001")]
    monkeypatch.setattr(list_ports, "comports", lambda *a: ports)
    locked = {"/dev/hidraw4", "/dev/ttyUSB0"}  # there, but this user may not open them
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: str(p) not in locked
                        if str(p).startswith("/dev/") else real(p, mode, **kw))


def test_kinds_come_from_the_ids_and_the_bus():
    assert kind_of(0x054C, 0x05C4, 1, 0)[0] == "dualshock4-usb"
    assert kind_of(0x054C, 0x05C4, 2, 0)[0] == "dualshock4-bt"
    assert kind_of(0x054C, 0x09CC, None, -1)[0] == "dualshock4-bt"  # no bus_type: the interface
    assert kind_of(0x054C, 0x0CE6, None, 3)[0] == "dualsense-usb"
    assert kind_of(0x057E, 0x2006, 2, -1)[0] == "joycon-l"
    assert kind_of(0x057E, 0x2009, 1, 0)[0] == "procontroller-usb"
    assert kind_of(0x046D, 0xC52B, 1, 2) is None
    kinds = {kind_of(v, p, b, i)[0] for (v, p) in ((0x054C, 0x05C4), (0x054C, 0x0CE6), (0x057E, 0x2006),
                                                     (0x057E, 0x2007), (0x057E, 0x2009))
             for b, i in ((1, 0), (2, -1))}
    assert kinds == set(DEVICE_KINDS)  # the closed list, no more and no less


def test_devices_lists_what_is_there_and_says_how_to_open_what_is_locked(plugged, capsys):
    assert main(["devices"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4  # the port and three controllers; the mouse receiver is not listed
    port, ds4, dualsense, joycon = lines
    assert port.startswith("serial") and "/dev/ttyUSB0 [10c4:ea60]" in port and "dialout" in port
    assert ds4.startswith("dualshock4-usb") and "054c:09cc" in ds4 and ds4.endswith("usable")
    assert dualsense.startswith("dualsense-bt") and "udev" in dualsense and "054c" in dualsense
    assert "70-wisp-hmi.rules" in dualsense and "plug the controller in again" in dualsense
    assert joycon.startswith("joycon-r") and "accelerometer, gyroscope" in joycon
    assert main(["ports"]) == 0  # the old name stays
    assert capsys.readouterr().out.splitlines() == lines


def test_devices_json_for_scripts(plugged, capsys):
    assert main(["devices", "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    assert [d["kind"] for d in found] == ["serial", "dualshock4-usb", "dualsense-bt", "joycon-r"]
    by_path = {d["path"]: d for d in found}
    assert by_path["/dev/hidraw4"]["readable"] is False and by_path["/dev/hidraw3"]["readable"]
    assert by_path["/dev/hidraw3"]["serial_number"] == "a1"


def test_nothing_plugged_in_and_no_hid_library(monkeypatch, capsys):
    monkeypatch.setattr(list_ports, "comports", lambda *a: [])

    def broken():
        raise ImportError("libhidapi-hidraw.so.0: cannot open shared object file")

    monkeypatch.setattr(hid, "enumerate", lambda *a: [])
    assert main(["devices"]) == 0
    assert "nothing found: plug in the base station or a controller" in capsys.readouterr().out
    import builtins

    real_import = builtins.__import__
    monkeypatch.setattr(builtins, "__import__", lambda name, *a, **k: broken() if name == "hid"
                        else real_import(name, *a, **k))
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    assert "HID devices not listed: the hidapi library cannot be loaded" in out
