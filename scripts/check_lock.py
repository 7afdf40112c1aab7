"""Check installed versions against the lock (envs/_lock/requirements.txt).

    python scripts/check_lock.py [LOCK]
        The running interpreter must hold exactly the lock's pins for its Python and
        platform: every locked package at its locked version, and nothing else but
        the project itself and pip. Exit 1 with the differences otherwise.
    python scripts/check_lock.py --against FILE --python 3.10 [LOCK]
        FILE (flat ``name==version`` lines, e.g. a per-platform resolution) must equal
        the lock's pins for that Python on Linux x86-64 (used by scripts/lock.sh).
    python scripts/check_lock.py --extras [LOCK]
        Print the installed packages the lock does not list (one a line; used by
        scripts/setup.sh to remove them).
    python scripts/check_lock.py --pins LOCK [NAME ...]
        Print the lock's pins (with markers), less NAMEs, as a constraints file.

Run with the project's interpreter (``.venv/bin/python scripts/check_lock.py``);
envs.provenance is loaded from this checkout, so the check needs only ``packaging``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from envs import provenance  # noqa: E402

ALLOWED_EXTRA = {"lmds-bench", "pip"}  # the project itself; the venv's installer
LINUX = {"sys_platform": "linux", "platform_system": "Linux", "platform_machine": "x86_64"}


def _diff(got: dict[str, str | None], want: dict[str, str], what: str) -> list[str]:
    lines = []
    for name in sorted(set(got) | set(want)):
        have, pin = got.get(name), want.get(name)
        if name in ALLOWED_EXTRA and pin is None:
            continue
        if pin is None:
            lines.append(f"  {name}=={have}: {what} but not in the lock")
        elif have is None:
            lines.append(f"  {name}: locked {pin}, missing from {what}")
        elif have != pin:
            lines.append(f"  {name}: {what} {have}, locked {pin}")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("lock", nargs="?", default=str(ROOT / "envs/_lock/requirements.txt"))
    p.add_argument("names", nargs="*", help="with --pins: packages to leave out")
    p.add_argument("--pins", action="store_true", help="print the lock's pins")
    p.add_argument("--extras", action="store_true", help="print installed packages not locked")
    p.add_argument("--against", metavar="FILE", help="a flat resolution to compare")
    p.add_argument("--python", help="with --against: the Python version it was made for")
    args = p.parse_args(argv)
    text = Path(args.lock).read_text(encoding="utf-8")
    if args.pins:
        drop = {provenance.normalize(n) for n in args.names}
        for e in provenance.parse_lock(text):
            if e.name not in drop:
                print(f"{e.name}=={e.version}" + (f" ; {e.marker}" if e.marker else ""))
        return 0
    if args.extras:
        want = provenance.locked_versions(text)
        for name in sorted(set(provenance.installed_versions()) - set(want) - ALLOWED_EXTRA):
            print(name)
        return 0
    if args.against:
        if not args.python:
            p.error("--against needs --python")
        want = provenance.locked_versions(text, python=args.python, system=LINUX)
        got = {
            e.name: e.version
            for e in provenance.parse_lock(Path(args.against).read_text(encoding="utf-8"))
        }
        what = f"the Python {args.python} resolution"
    else:
        want = provenance.locked_versions(text)
        got = provenance.installed_versions()
        what = f"installed in {sys.prefix}"
    lines = _diff(got, want, what)
    if lines:
        print(f"check_lock: {len(lines)} difference(s) from {args.lock}:", file=sys.stderr)
        print("\n".join(lines), file=sys.stderr)
        return 1
    print(f"check_lock: {what}: exactly the {len(want)} locked versions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
