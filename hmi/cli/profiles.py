"""``hmi profile show|validate|set|diff`` for caregivers who prefer the terminal."""

from __future__ import annotations


def add_parsers(sub) -> None:
    p = sub.add_parser("profile", help="show, check, change or compare a profile",
                       description="Profiles are TOML files (docs/profiles.md; examples in "
                       "profiles/). Errors name the file, line and field. 'set' keeps the "
                       "file's comments and only writes a valid profile.")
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


def profile(args, _console) -> list[str]:
    from hmi.profiles import editing
    from hmi.profiles.schema import load

    if args.step == "show":
        return editing.show(args.profile)
    if args.step == "validate":
        profile = load(args.profile)
        return [f"{args.profile} is a valid profile ({profile['name']}): "
                f"{len(profile['sensors'])} sensors, {len(profile['bindings'])} bindings"]
    if args.step == "set":
        return editing.set_value(args.profile, args.field, args.value)
    return editing.diff(args.a, args.b)


JOBS = {"profile": profile}
