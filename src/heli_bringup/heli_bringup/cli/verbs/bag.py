"""``heli bag info|recover``: a bag's topics and counts (like ros2 bag info); a killed recorder's bag made whole."""

from __future__ import annotations

import datetime
from pathlib import Path

from heli_nodekit.exit_codes import Exit

from ..api import open_bag, sub_parser

NAME = "bag"
HELP = "bag tools: info, recover"


def add_arguments(bg) -> None:
    bs = bg.add_subparsers(dest="bag_cmd", required=True, metavar="TOOL")
    bi = sub_parser(bs, "info", help="topics, types, counts and duration (like ros2 bag info)")
    bi.add_argument("bag")
    bi.add_argument("--published", action="store_true",
                    help="also compare with what each node reports it published (from /diagnostics in the bag)")
    br = sub_parser(bs, "recover", help="rebuild the summary and metadata.yaml of a bag whose recorder was killed")
    br.add_argument("bag")


def main(args) -> int:
    return info(args) if args.bag_cmd == "info" else recover(args)


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}"
        n /= 1024
    return ""


def _when(ns: int) -> str:
    """A log time as ``ros2 bag info`` shows it: the date (UTC) and the seconds."""
    stamp = datetime.datetime.fromtimestamp(ns * 1e-9, tz=datetime.timezone.utc)
    return f"{stamp:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000:09d} UTC ({ns * 1e-9:.9f} s)"


def info(args) -> int:
    from heli_bag.counts import counts_of_bag
    from heli_bag.storage import read_counts, read_info, read_parameters

    from ...bag_tools import non_defaults

    bag = open_bag(args.bag)
    info = read_info(bag)
    files = [info.path] if bag.is_file() else sorted(bag.glob("*.mcap"))
    print(f"Files:             {', '.join(f.name for f in files)}")
    print(f"Bag size:          {_size(sum(f.stat().st_size for f in files))}")
    print("Storage id:        mcap")
    print(f"Compression:       {info.compression} (per chunk)")
    print(f"Duration:          {(info.end_ns - info.start_ns) * 1e-9:.3f} s")
    print(f"Start:             {_when(info.start_ns)}")
    print(f"End:               {_when(info.end_ns)}")
    print(f"Messages:          {info.message_count}")
    w = max(len(t["name"]) for t in info.topics) if info.topics else 0
    tw = max(len(t["type"]) for t in info.topics) if info.topics else 0
    for i, t in enumerate(info.topics):
        head = "Topic information: " if i == 0 else " " * 19
        print(f"{head}Topic: {t['name']:{w}s} | Type: {t['type']:{tw}s} | Count: {t['count']} | "
              f"Serialization Format: cdr")
    params = read_parameters(bag)
    if params:
        print(f"Parameters of:     {', '.join(sorted(params))}")
        for line in non_defaults(params):
            print(f"  not the default: {line}")
    if args.published:
        rows = counts_of_bag(bag)
        lost = {t: p - r for t, (p, r) in rows.items() if p != r}
        whose = ("the recorder's count at the end" if read_counts(bag) is not None
                 else "the publishers' last /diagnostics in the bag")
        print(f"Published/recorded ({whose}):")
        for t, (p, r) in rows.items():
            print(f"  {t:{max(map(len, rows))}s}  {p:7d} / {r:7d}{'' if p == r else f'  ({p - r:+d})'}")
        print("  every published message recorded" if not lost else f"  missing: {lost}")
    return Exit.OK


def recover(args) -> int:
    from heli_bag.storage import recover as recover_bag

    path, n = recover_bag(Path(args.bag))
    print(f"heli: recovered {n} messages into {path} (original kept as {path.name}.orig); metadata.yaml rewritten")
    return Exit.OK
