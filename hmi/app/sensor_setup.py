"""What the live session knows of each sensor before it starts: its calibration (its file; a
device's own; the simulated rigs'), how it sits on its body segment (the range-of-motion session
measured with it), and that session's ranges (the pointer's gains)."""

from __future__ import annotations

import glob
import json
import os

from hmi.app.data_home import user_paths
from hmi.errors import HmiError
from hmi.fusion.rom import PARTIAL


def latest_rom(user: str, site: str, rom_file: str = "latest") -> tuple[dict, str] | tuple[None, None]:
    """The range-of-motion session the pointer's gains come from, and its file: ``rom_file``
    ([sensitivity] rom_file, a file name in the user's rom folder), or with ``latest`` the
    newest session for the body site (``(None, None)`` before the first one)."""
    folder = user_paths(user).folder / "rom"
    if rom_file != "latest":
        if os.path.basename(rom_file) != rom_file or rom_file in (".", ".."):
            raise HmiError(f"[sensitivity] rom_file = {rom_file!r}: give a file name in the user's "
                           f"rom folder ({folder}), without a folder, or latest")
        path = folder / rom_file
        if not path.is_file():
            raise HmiError(f"[sensitivity] rom_file = {rom_file!r}: no such file in {folder}; "
                           "run hmi rom, or set rom_file = \"latest\"")
        files = [str(path)]
    else:
        files = sorted(f for f in glob.glob(str(folder / f"rom-{site}-*.json"))
                       if not f.endswith(PARTIAL + ".json"))  # gains from complete sessions only
    if not files:
        return None, None
    try:
        with open(files[-1], encoding="utf-8") as fh:
            return json.load(fh), files[-1]
    except (OSError, ValueError) as exc:
        raise HmiError(f"cannot read the range of motion in {files[-1]} ({exc}): run hmi rom "
                       "again, or set [sensitivity] scale_from_rom = false") from None


def calibrations_for(profile: dict, paths: dict, simulated_seed: int | None, devices: dict,
                     keep_simulated: bool = True):
    """Each sensor's calibration: its file; for a device that calibrates itself (a game
    controller), its own calibration when there is no file yet (kept as the file's start when
    the profile names one); on the simulator, one made on the simulated rigs (kept too, unless
    ``keep_simulated`` is false: the workbench's simulated runs leave a real user's files
    alone)."""
    from hmi.calibration import calibration_file as cf
    from hmi.files import atomic_write

    cals, notes = {}, []
    for sensor in profile["sensors"]:
        sid = sensor["id"]
        path = paths[sid]
        device = devices.get(sid)
        if path is not None and path.is_file():
            cals[sid] = cf.load(str(path))
            if device is not None:
                cf.check_device(cals[sid], str(path), device.kind, device.serial)
            continue
        if device is not None:
            from hmi.calibration.device_calibration import from_device

            cals[sid] = from_device(device.kind, device.serial, device.calibration, sid)
            what = f"sensor {sid}: the {device.kind}'s own calibration ({device.calibration.source})"
        elif simulated_seed is not None:
            from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp

            cals[sid] = calibrate_simulated_wisp(simulated_seed, sid)
            what = f"sensor {sid}: calibrated on the simulated rigs"
        else:
            where = path or "(no calibration named in [[sensors]])"
            raise HmiError(f"sensor {sid} has no calibration at {where}: calibrate it (hmi "
                           "calibrate), or set its calibration file in the profile")
        if path is not None and (device is not None or keep_simulated):  # kept, as a clinic would keep it
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(str(path), [json.dumps(cals[sid].to_dict(), indent=2) + "\n"])
            notes.append(f"{what}, saved {path}")
        else:
            notes.append(f"{what} (name a calibration file in [[sensors]] to keep it)")
    return cals, notes


def alignment_for(user: str, sid: int, site, calibration):
    """How the sensor sits on its body segment: as the newest range-of-motion session measured it
    with this very sensor (its id, and its device where it names one), else along the segment's
    axes. Returns the alignment and a note (or "")."""
    import numpy as np

    from hmi.fusion.body import SegmentAlignment

    rom, path = latest_rom(user, site.label)
    measured = (rom or {}).get("alignment") or {}
    if not measured:
        return SegmentAlignment.identity(site), ""
    if measured.get("sensor") != {"id": sid, "device": calibration.device}:
        return SegmentAlignment.identity(site), (
            f"sensor {sid}: the range of motion in {path} was measured with another sensor (or "
            "before sensors were recorded in it): its alignment is not used; run hmi rom with this one")
    matrix = np.asarray(measured.get("segment_to_sensor"), dtype=float)
    if matrix.shape != (3, 3) or not np.allclose(matrix.T @ matrix, np.eye(3), atol=1e-3):
        raise HmiError(f"the alignment in {path} is not a rotation: run hmi rom again")
    return SegmentAlignment(site, matrix), f"sensor {sid}: on the {site.label} as measured in {path}"
