"""``cursorial cache``: what the cache of compiled libraries and serialised functions holds, per folder;
``--prune-days D`` removes entries not used for D days, ``--clear`` every entry (:mod:`robots.cache`).
Removing is always safe: a later run builds what it needs again (seconds to a minute per robot)."""

from __future__ import annotations

import argparse
import json

from robots.errors import CursorialError


def _folders(value: str) -> list[str]:
    from robots.cache import CACHE_FOLDERS

    names = [v.strip() for v in value.split(",") if v.strip()]
    for name in names:
        if name not in CACHE_FOLDERS:
            raise argparse.ArgumentTypeError(f"{name!r} is not a cache folder; choose from {', '.join(CACHE_FOLDERS)}")
    return names


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("cache", help="the cache of compiled code: size per folder, prune old entries, clear")
    act = p.add_mutually_exclusive_group()
    act.add_argument("--prune-days", type=float, default=None, metavar="D", help="remove entries not used for D days")
    act.add_argument("--clear", action="store_true", help="remove every entry")
    p.add_argument("--folders", type=_folders, default=None, help="comma-separated folders (default: all)")
    p.add_argument("--dry-run", action="store_true", help="with --prune-days or --clear: count, remove nothing")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=_run)


def _mb(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def _run(args: argparse.Namespace) -> int:
    from robots.cache import cache_dir, prune, usage

    if args.dry_run and args.prune_days is None and not args.clear:
        raise CursorialError("--dry-run: give --prune-days D or --clear with it")
    out: dict = {"cache": str(cache_dir())}
    if args.prune_days is not None or args.clear:
        result = prune(None if args.clear else args.prune_days, args.folders, dry_run=args.dry_run)
        out["removed" if not args.dry_run else "would_remove"] = {
            "files": result.removed_files,
            "bytes": result.removed_bytes,
        }
        out["kept_files"] = result.kept_files
    folders = [u for u in usage() if args.folders is None or u.name in args.folders]
    out["folders"] = {
        u.name: {"files": u.files, "bytes": u.bytes, "newest_days": u.newest_days, "oldest_days": u.oldest_days}
        for u in folders
    }
    out["total_bytes"] = sum(u.bytes for u in folders)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"cache: {out['cache']}")
    for key in ("removed", "would_remove"):
        if key in out:
            print(f"{key.replace('_', ' ')}: {out[key]['files']} files, {_mb(out[key]['bytes'])}")
    for u in folders:
        age = "" if u.oldest_days is None else f", last used {u.newest_days:.1f}-{u.oldest_days:.1f} days ago"
        print(f"  {u.name:16s} {u.files:6d} files {_mb(u.bytes):>10s}{age}  ({u.what})")
    print(f"total: {_mb(out['total_bytes'])}")
    return 0
