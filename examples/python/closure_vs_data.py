"""The default wound protocol (paper Table 1) against the measured wing-disc wound area.

    pip install ./python matplotlib
    python examples/python/closure_vs_data.py [--out out/python_run] [--set material.eps_w=3.0 ...]

Writes every output of `epimech run` to --out and the plot `closure_vs_data.png` beside
them; the measured curve is read from data/wing_disc_wound_area.csv in this repository.
"""

import argparse
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")  # files only: the script also runs where there is no display
import matplotlib.pyplot as plt

import epimech

DATA = pathlib.Path(__file__).resolve().parents[2] / "data" / "wing_disc_wound_area.csv"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/python_run", help="output folder")
    ap.add_argument("--data", default=str(DATA), help="measured A(t) (CSV time_min, area_percent)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a key")
    args = ap.parse_args()

    overrides = {}
    for s in args.set:
        key, _, value = s.partition("=")
        try:
            overrides[key] = float(value) if "." in value or "e" in value else int(value)
        except ValueError:
            overrides[key] = value
    data = pathlib.Path(args.data)
    if data.is_file():
        overrides["output.data_file"] = str(data)  # also drawn in wound_area.png

    run = epimech.run(out=args.out, raise_on_stop=False, **overrides)
    print(run)
    t, a = run.closure_curve()

    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(t / 60.0, 100.0 * a, label="model (epimech, Table 1)")
    if data.is_file():
        m = epimech.read_series(data)
        ax.errorbar(
            m["time_s"] / 60.0,
            100.0 * m["wound_area_rel"],
            yerr=None if m["std"] is None else 100.0 * m["std"],
            fmt="o",
            ms=3,
            label=f"measured ({data.name})",
        )
    else:
        print(f"note: {data} not found, plotting the model only", file=sys.stderr)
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
