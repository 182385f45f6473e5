"""``hmi profile show|validate|set|diff`` for caregivers who prefer the terminal."""

from __future__ import annotations


def add_parsers(sub) -> None:
    p = sub.add_parser("profile", help="show, check, change or compare a profile",
                       description="Profiles are TOML files (docs/profiles.md; examples in "
                       "profiles/). Errors name the file, line and field. 'set' keeps the "
                       "file's comments and only writes a valid profile.")
    p.add_argument("--user", default="default",
                   help="a profile named without a path is looked up in this user's profiles "
                   "folder, then among the examples (default 'default')")
    steps = p.add_subparsers(dest="step", metavar="STEP", required=True)
    s = steps.add_parser("show", help="every setting in force, defaults included")
    s.add_argument("profile", metavar="PROFILE.toml")
    s = steps.add_parser("validate", help="check a profile")
    s.add_argument("profile", metavar="PROFILE.toml")
    s = steps.add_parser("set", help="change one setting, e.g. pointer.gain_px_per_deg 10",
                         description="Sets one field to a TOML value (12.5, true, \"enter\"; a "
                         "bare word is a string). Dotted names; bindings[0].key for lists.")
    s.add_argument("profile", metavar="PROFILE.toml")
    s.add_argument("field", metavar="FIELD")
    s.add_argument("value", metavar="VALUE")
    s = steps.add_parser("diff", help="the settings that differ between two profiles")
    s.add_argument("a", metavar="A.toml")
    s.add_argument("b", metavar="B.toml")


def _find(name: str, user: str, *, to_edit: bool = False) -> str:
    """A path as given, else a name looked up as ``hmi run`` does; an example that ships with
    wisp-hmi is never edited in place."""
    import os

    from hmi import bundled
    from hmi.app.live_session import resolve_profile
    from hmi.errors import HmiError

    path = resolve_profile(name, user)
    if to_edit and os.path.dirname(os.path.abspath(path)) == str(bundled.profiles_folder()):
        raise HmiError(f"{path} is an example that ships with wisp-hmi: copy it into the user's "
                       "profiles folder (hmi paths) and change the copy")
    return path


def profile(args, _console) -> list[str]:
    from hmi.app.profile_check import check_profile
    from hmi.profiles import editing
    from hmi.profiles.schema import load

    if args.step == "show":
        return editing.show(_find(args.profile, args.user))
    if args.step == "validate":
        path = _find(args.profile, args.user)
        profile = load(path)
        check = check_profile(profile, user=args.user)
        return [f"{path} is a valid profile ({profile['name']}): "
                f"{len(profile['sensors'])} sensors, {len(profile['bindings'])} bindings",
                *check.notes]
    if args.step == "set":
        return editing.set_value(_find(args.profile, args.user, to_edit=True), args.field, args.value,
                                 check=lambda changed: check_profile(changed, user=args.user).notes)
    return editing.diff(_find(args.a, args.user), _find(args.b, args.user))


JOBS = {"profile": profile}
