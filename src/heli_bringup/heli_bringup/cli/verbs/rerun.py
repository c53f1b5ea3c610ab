"""``heli rerun``: offline what-if — a bag's recorded measurements through another controller."""

from __future__ import annotations

from pathlib import Path

from heli_control import CONTROLLERS
from heli_nodekit.exit_codes import Exit

from ..api import open_bag

NAME = "rerun"
HELP = "offline what-if: recorded measurements through another controller"


def add_arguments(rr) -> None:
    rr.add_argument("bag")
    rr.add_argument("--controller", choices=CONTROLLERS, help="another controller (default: the recorded one)")
    rr.add_argument("--set", nargs="+", default=[], metavar="heli_controller.PARAM=VALUE", dest="sets",
                    help="controller parameters, as for run --set, e.g. heli_controller.k1=[12.0,12.0]")
    rr.add_argument("--out", help="output directory (default: BAG/rerun-CONTROLLER, a new one for each rerun: "
                                  "-2, -3, ... after the first)")


def main(args) -> int:
    from heli_control.figures import write_rerun_figure

    from ...bag_tools import parse_controller_sets, rerun
    from ...results import rerun_record, scenario_title, write_metrics

    parse_controller_sets(args.sets)  # the command line first
    r = rerun(open_bag(args.bag), args.sets, args.controller)
    changes = ", ".join(f"{k}={v}" for k, v in r.changed.items())
    print(f"rerun of {r.bag}: {r.steps} recorded steps through {r.controller}"
          + (f"; overridden from t = 0: {changes}" if changes else " (recorded parameters)"))
    for t, change in r.timeline:
        print(f"  recorded live change applied at t = {t:.3f} s: " + ", ".join(f"{k}={v}" for k, v in change.items()))
    for t, name in r.overridden:
        print(f"  recorded live change of {name} at t = {t:.3f} s not applied: --set fixes it from t = 0")
    print("open loop: the recorded measurements are replayed; the plant does not react to the new commands")
    print(f"reference recomputed from the recorded parameters: max |x_d - recorded| = {r.reference_max_error:.2e} rad")
    print(f"{'axis':5s}  {'rms u rec':>10s}  {'rms u new':>10s}  {'rms diff':>10s}  {'max diff':>10s}  (V)")
    for row in r.rows:
        print(f"{row['axis']:5s}  {row['rms_recorded']:10.4f}  {row['rms_rerun']:10.4f}  {row['rms_diff']:10.4f}  "
              f"{row['max_abs_diff']:10.4f}")
    out = Path(args.out) if args.out else new_dir((r.bag if r.bag.is_dir() else r.bag.parent) / f"rerun-{r.controller}")
    path = write_metrics(out, "rerun", [rerun_record(r)])
    title = scenario_title(r.trajectory.scenario, r.controller)
    fig = write_rerun_figure(r.t, r.u_recorded, r.u_rerun, out / "rerun.png", title=title,
                             changes=f"changed from t = 0: {changes}" if changes else "recorded parameters"
                             + (f" and their {len(r.timeline)} live changes" if r.timeline else ""))
    print(f"wrote {path} and {fig.name} in {out}")
    return Exit.OK


def new_dir(base: Path) -> Path:
    """``base``, or ``base-2``, ``base-3``, ...: the first that does not exist (a rerun never overwrites another)."""
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out
