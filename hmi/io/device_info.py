"""Who a connected device is and how it calibrates itself, whatever its family (a game
controller, a phone, a microcontroller board), and what a log keeps of it so that a replay
decodes and calibrates as the live run did."""

from __future__ import annotations

from dataclasses import dataclass, field

from hmi.io import hid_reports


@dataclass(frozen=True)
class DeviceInfo:
    """A device by sensor id: its kind, serial and its own calibration."""

    kind: str
    serial: str
    product: str
    calibration: hid_reports.Calibration
    replies: dict = field(default_factory=dict)
    """What the device answered at start-up, for the log: a controller's ``feature`` (hex) or
    ``spi`` {address: hex}, a phone's ``mag`` (carried or not), a board's ``header``."""


def device_meta(info: DeviceInfo) -> dict:
    """What a log keeps of a device."""
    return {"kind": info.kind, "serial": info.serial, "product": info.product,
            "replies": info.replies}


def device_from_meta(meta: dict) -> DeviceInfo:
    """A logged device again, its calibration from the replies it gave (as when it was live)."""
    kind, replies = meta["kind"], meta.get("replies") or {}
    if kind.startswith("phone-"):
        from hmi.io.phone import phone_calibration

        cal = phone_calibration(f"the phone's own calibrated values ({kind})")
    elif kind == "mcu-serial":
        from hmi.io.mcu_serial import McuHeader

        cal = McuHeader(replies.get("header", "")).calibration()
    elif kind in hid_reports.SWITCH_KINDS:
        spi = {int(a, 16): bytes.fromhex(d) for a, d in (replies.get("spi") or {}).items()}
        cal = hid_reports.switch_calibration(spi)
    else:
        feature = bytes.fromhex(replies.get("feature", ""))
        want = hid_reports.CALIBRATION_FEATURE[kind]
        cal = (hid_reports.calibration(kind, feature) if len(feature) >= 35 and feature[0] == want
               else hid_reports.nominal("no calibration reply in the log"))
    return DeviceInfo(kind, meta.get("serial", ""), meta.get("product", kind), cal, replies)


def logged_devices(meta: dict) -> dict[int, DeviceInfo]:
    """The devices a log's metadata names, by sensor id (none for a WISP log)."""
    return {int(sid): device_from_meta(d) for sid, d in (meta.get("devices") or {}).items()}
