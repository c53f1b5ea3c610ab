"""``heli identify``: a preset file of the rig from the bags of an identification run (``heli run ... --excite``)."""

from __future__ import annotations

import sys
from pathlib import Path

from heli_nodekit.exit_codes import Exit

from ..api import open_bag, preset

NAME = "identify"
HELP = "fit the plant's model to identification runs (heli run --excite): a preset file, a table and a figure"


def add_arguments(p) -> None:
    p.add_argument("bags", nargs="+", metavar="BAG", help="one bag (its last quarter validates) or more (the last "
                   "validates the fit on the others)")
    p.add_argument("--out", required=True, metavar="FILE", help="the preset file to write (e.g. my_rig.yaml)")
    p.add_argument("--preset", type=preset, metavar="NAME|FILE",
                   help="the model to start from, whose inertias, mass, l_cm and g are kept (default: the bag's)")
    p.add_argument("--name", help="the preset's name (default: the file's stem)")
    p.add_argument("--figure", metavar="PNG", help="measured against simulated angles (default: beside --out)")


def main(args) -> int:
    from ...identify import figure, identify_bags, preset_text, table_lines

    out = Path(args.out)
    bags = [open_bag(b) for b in args.bags]
    try:
        fit, base, encoder = identify_bags(bags, args.preset, name=args.name or out.stem)
    except ValueError as e:
        print(f"heli identify: {e}", file=sys.stderr)
        return Exit.FAILED
    print(f"identified from {len(bags)} bag{'s' * (len(bags) > 1)}, starting from the {base.name} preset"
          f"{' (encoder angles: half a count added)' if encoder else ''}:")
    print("\n".join(table_lines(fit, base)))
    out.write_text(preset_text(fit, base, [str(b) for b in bags]))
    png = figure(fit, Path(args.figure) if args.figure else out.with_suffix(".png"))
    print(f"wrote {out} and {png}; use it: heli batch --preset {out}, heli run sim --preset {out}")
    return Exit.OK
