"""`slrs cache list` and `slrs cache clear`: the cache of built roadmaps, swept volumes and voxel maps."""

from __future__ import annotations

import argparse
import json

from slrs.cli.args import days


def cmd_cache(args: argparse.Namespace) -> int:
    """`slrs cache list` and `slrs cache clear [--older-than DAYS]`."""
    from slrs.core import cache

    if args.action == "clear":
        files = cache.clear(args.older_than)
    else:
        files = cache.entries()
    total = sum(e.bytes for e in files)
    if args.json:
        print(json.dumps({"dir": str(cache.cache_dir()), "action": args.action, "files": len(files), "bytes": total,
                          "max_bytes": cache.max_bytes(),
                          "entries": [{"file": e.path.name, "name": e.name, "bytes": e.bytes,
                                       "age_days": round(e.age_days, 3)} for e in files]}))
        return 0
    if args.action == "clear":
        print(f"removed {len(files)} files, {total / 1e6:,.1f} MB from {cache.cache_dir()}")
        return 0
    cap = cache.max_bytes()
    limit = f"cap {cap / 1e9:g} GB, SLRS_CACHE_MAX_GB" if cap else "no cap"
    print(f"{cache.cache_dir()}: {len(files)} files, {total / 1e6:,.1f} MB ({limit})")
    for e in sorted(files, key=lambda e: -e.used):
        print(f"  {e.bytes / 1e6:10,.1f} MB  {e.age_days:7.1f} days  {e.name:12s} {e.path.name}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("cache", help="list or clear the cache of built roadmaps, swept volumes and voxel maps")
    csub = p.add_subparsers(dest="action", required=True)
    c = csub.add_parser("list", help="cache files, most recently used first")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_cache)
    c = csub.add_parser("clear", help="delete cache files (all, or those unused for more than --older-than days)")
    c.add_argument("--older-than", type=days, default=None, metavar="DAYS",
                   help="only files last used more than DAYS days ago")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_cache)
