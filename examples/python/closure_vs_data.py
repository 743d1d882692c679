"""The default wound protocol (paper Table 1) against the measured wing-disc wound area.

    pip install './python[plot]'
    python examples/python/closure_vs_data.py [--out out/python_run] [--set purse_string.eps_w=3.0 ...]

Writes every output of `epimech run` to --out and the plot `closure_vs_data.png` beside
them. The measured curve is the series built into epimech (data/wing_disc_wound_area.csv),
or --data FILE. `--set` reads values as `epimech run --set` does (TOML: `output.movie=false`,
`wound.centre=[0.5, 0.0]`, bare words as strings).
"""

import argparse
import pathlib
import sys
from typing import Any, Dict, List

import epimech


def overrides_of(assignments: List[str]) -> Dict[str, Any]:
    """The `--set key=value` arguments as overrides of epimech.run."""
    return dict(epimech.parse_assignment(s) for s in assignments)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/python_run", help="output folder")
    ap.add_argument("--data", default=None, help="measured A(t) (CSV time_min, area_percent); default: built in")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a key")
    args = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")  # files only: the script also runs where there is no display
    import matplotlib.pyplot as plt

    overrides = overrides_of(args.set)
    if args.data is not None:
        overrides["output.data_file"] = args.data  # also drawn in wound_area.png
    run = epimech.run(out=args.out, raise_on_stop=False, **overrides)
    print(run)
    t, a = run.closure_curve()

    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(t / 60.0, 100.0 * a, label="model (epimech, Table 1)")
    data = run.config["output"]["data_file"]
    if data:
        m = epimech.read_series(data)
        ax.errorbar(
            m["time_s"] / 60.0,
            100.0 * m["wound_area_rel"],
            yerr=None if m["std"] is None else 100.0 * m["std"],
            fmt="o",
            ms=3,
            label="measured" if data == epimech.EMBEDDED else f"measured ({pathlib.Path(data).name})",
        )
    s = run.summary
    if s["closure_time_s"] is not None:
        ax.axvline(s["closure_time_s"] / 60.0, color="grey", ls=":", label="model closure")
    ax.set_xlabel("time after ablation (min)")
    ax.set_ylabel("wound area A / A(t_ab) (%)")
    ax.legend()
    fig.tight_layout()
    png = pathlib.Path(args.out) / "closure_vs_data.png"
    fig.savefig(png, dpi=150)
    print(f"plot: {png}; movie: {pathlib.Path(args.out) / 'closure.gif'}")
    return 0 if run.completed else 1


if __name__ == "__main__":
    sys.exit(main())
