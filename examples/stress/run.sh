#!/usr/bin/env bash
# The stress matrix of issue 10: runs every sweep of the matrix into OUTDIR, then writes
# one table of all runs (OUTDIR/matrix.csv, OUTDIR/matrix.md) and a count of outcomes.
#
#   EPIMECH=/path/to/epimech examples/stress/run.sh OUTDIR [--quick] [--resume] [--collect]
#
#   EPIMECH   the binary to test (default: target/release/epimech of this repository)
#   JOBS      worker threads per sweep (default 1; sweeps run one after the other)
#   --quick   the reduced matrix (examples/stress/quick_*.toml; small tissues, CI gate)
#             instead of the full one (examples/studies/*.toml and every other
#             examples/stress/*.toml)
#   --resume  continue an interrupted matrix in an existing OUTDIR (same binary only:
#             `epimech sweep` reads finished runs back by configuration, not by binary,
#             so a different binary must get a fresh OUTDIR)
#   --collect only rebuild matrix.csv / matrix.md from the sweeps already in OUTDIR
#
# Exit status: 0 when every run closed or reached t_end; 1 when any run ended in a
# numerical stop (completed = false, stop_reason "stopped: ..."); 2 when a sweep or a run
# could not be run at all (bad sweep file, run without summary, interrupted run).
# Needs bash and python3 (standard library only, >= 3.11 for tomllib).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
epimech="${EPIMECH:-$root/target/release/epimech}"
jobs="${JOBS:-1}"

usage() { echo "usage: EPIMECH=/path/to/epimech $0 OUTDIR [--quick] [--resume] [--collect]" >&2; exit 2; }
out="" quick=0 resume=0 collect=0
for a in "$@"; do
    case "$a" in
        --quick) quick=1 ;;
        --resume) resume=1 ;;
        --collect) collect=1 ;;
        -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
        -*) usage ;;
        *) [ -z "$out" ] || usage; out="$a" ;;
    esac
done
[ -n "$out" ] || usage
if [ "$collect" = 1 ]; then
    [ -f "$out/sweeps.csv" ] || { echo "error: $out/sweeps.csv not found" >&2; exit 2; }
    run=0
else
    run=1
fi
if [ "$run" = 1 ]; then
[ -x "$epimech" ] || { echo "error: EPIMECH=$epimech is not an executable" >&2; exit 2; }
command -v python3 >/dev/null || { echo "error: python3 is needed" >&2; exit 2; }

if [ "$quick" = 1 ]; then
    files=("$here"/quick_*.toml)
    mode=quick
else
    files=("$root"/examples/studies/*.toml)
    for f in "$here"/*.toml; do
        case "$(basename "$f")" in quick_*) ;; *) files+=("$f") ;; esac
    done
    mode=full
fi
[ -e "${files[0]}" ] || { echo "error: no sweep files for the $mode matrix" >&2; exit 2; }

sum="$(sha256sum "$epimech" | cut -d' ' -f1)"
if [ -d "$out" ] && [ -n "$(ls -A "$out")" ]; then
    if [ "$resume" != 1 ]; then
        echo "error: $out is not empty; use a fresh OUTDIR (or --resume with the same binary)" >&2
        exit 2
    fi
    if [ "$(sed -n 's/^sha256 = //p' "$out/binary.txt" 2>/dev/null)" != "$sum" ]; then
        echo "error: $out was written by another binary (see $out/binary.txt); use a fresh OUTDIR" >&2
        exit 2
    fi
fi
mkdir -p "$out"
out="$(cd "$out" && pwd)"
{
    echo "path = $epimech"
    echo "sha256 = $sum"
    echo "version = $("$epimech" --version 2>/dev/null || echo unknown)"
    echo "mode = $mode"
    echo "jobs = $jobs"
    echo "started = $(date -u +%Y-%m-%dT%H:%M:%SZ)"
    echo "cores = $(nproc 2>/dev/null || echo unknown)"
    echo "load_at_start = $(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo unknown)"
} > "$out/binary.txt"

# One line per sweep: file, exit code, measured wall and CPU (user + sys) time of the
# whole sweep process.
echo "sweep,file,exit,wall_s,cpu_s" > "$out/sweeps.csv"
TIMEFORMAT='%R %U %S'
for f in "${files[@]}"; do
    name="$(basename "$f" .toml)"
    set +e
    { time "$epimech" sweep "$f" --out "$out/$name" --jobs "$jobs" > "$out/$name.log" 2>&1 ; } 2> "$out/$name.time"
    rc=$?
    set -e
    read -r wall usr sys < <(tail -n 1 "$out/$name.time")
    cpu=$(python3 -c "print(f'{$usr + $sys:.2f}')")
    echo "$name,${f#"$root"/},$rc,$wall,$cpu" >> "$out/sweeps.csv"
    printf '%-28s exit %d  %8.1f s wall %8.1f s CPU  %s\n' "$name" "$rc" "$wall" "$cpu" "$(tail -n 1 "$out/$name.log")"
done
echo "finished = $(date -u +%Y-%m-%dT%H:%M:%SZ)" >> "$out/binary.txt"
echo "load_at_end = $(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo unknown)" >> "$out/binary.txt"
fi

exec python3 - "$out" <<'PY'
# Collects the matrix: one row per run of every sweep listed in OUTDIR/sweeps.csv.
import csv, os, re, sys, tomllib
from collections import Counter

out = sys.argv[1]
STEP = re.compile(r"step at t = (\S+) s with dt = (\S+) s failed after (\d+) cuts: (.*)", re.S)
RES = re.compile(r"‖R‖ = ([0-9.eE+-]+)")


def fnum(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def fmt(x, spec="{:.4g}"):
    return "" if x is None else spec.format(x)


def cause_class(cause):
    """Coarse class of a numerical stop from the failing criterion alone."""
    m = RES.search(cause)
    r = fnum(m.group(1)) if m else None
    if "turned inside out" in cause:
        if "all three of its cells are on the wound edge" in cause:
            return "inverted triangle (wound edge)"
        return "inverted triangle (not all on wound edge)"
    if "line search found no decrease" in cause:
        return "line search, ‖R‖ ≤ 1e-6" if r is not None and r <= 1e-6 else "line search, ‖R‖ > 1e-6"
    if "no convergence in" in cause:
        return "no convergence, ‖R‖ ≤ 1e-6" if r is not None and r <= 1e-6 else "no convergence, ‖R‖ > 1e-6"
    if "linear solve failed" in cause:
        return "linear solve"
    if "evaluation failed" in cause:
        return "evaluation (element)"
    if cause.startswith("mesh:"):
        return "mesh (remodelling)"
    return "other"


# Classes of docs/ROBUSTNESS.md, from the time series just before the stop: what preceded
# the failing step, not which test failed (that is the criterion).
CLASSES = {
    "T": "T: closure step right after a topology change (intercalation or GDT flips)",
    "E": "E: end-game, A/A_ab < 0.2, no topology change before the step",
    "S": "S: open wound (A/A_ab >= 0.2), no topology change before the step",
    "P-flip": "P-flip: preconditioning step right after GDT flips",
    "P": "P: preconditioning, no topology change before the step",
    "A": "A: the ablation solve (dt = 0)",
}


def stop_class(phase, d_remodel, a_rel):
    changed = d_remodel is not None and d_remodel > 0
    if phase == "precondition":
        return "P-flip" if changed else "P"
    if phase == "ablation":
        return "A"
    if changed:
        return "T"
    if a_rel is not None and a_rel == a_rel and a_rel < 0.2:
        return "E"
    return "S"


def read_series(path):
    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))
    except OSError:
        return []


rows = []
with open(os.path.join(out, "sweeps.csv"), newline="") as f:
    sweeps = list(csv.DictReader(f))
for sw in sweeps:
    name = sw["sweep"]
    d = os.path.join(out, name)
    scsv = os.path.join(d, "sweep.csv")
    try:
        with open(os.path.join(out, name + ".log")) as f:
            last = [l.strip() for l in f if l.strip()][-1:]
    except OSError:
        last = []
    # A sweep whose every member failed exits 1 but has written its rows: read them.
    all_failed = sw["exit"] == "1" and last and "every run of the sweep failed" in last[0]
    if (sw["exit"] != "0" and not all_failed) or not os.path.exists(scsv):
        rows.append({"sweep": name, "index": "", "config": "", "outcome": "sweep error",
                     "stop_reason": last[0] if last else f"exit {sw['exit']}",
                     "wall_s": fnum(sw["wall_s"])})
        continue
    with open(os.path.join(d, "sweep.toml"), "rb") as f:
        keys = [p["key"] for p in tomllib.load(f).get("parameter", [])]
    with open(scsv, newline="") as f:
        members = list(csv.DictReader(f))
    for m in members:
        row = {"sweep": name, "index": m["index"],
               "config": ", ".join(f"{k}={m[k]}" for k in keys),
               "dir": f"{name}/{m['dir']}", "wall_s": fnum(m["wall_s"])}
        rd = os.path.join(d, m["dir"])
        try:
            with open(os.path.join(rd, "summary.toml"), "rb") as f:
                summ = tomllib.load(f)
        except (OSError, tomllib.TOMLDecodeError):
            summ = None
        if summ is None or "result" not in summ:
            row.update(outcome="error", stop_reason=m["reason"] or "no summary.toml")
            rows.append(row)
            continue
        res = summ["result"]
        cfg = summ.get("config", {})
        row["wall_s"] = fnum(summ.get("wall_time_s")) or row["wall_s"]
        reason = res.get("stop_reason", "")
        for k in ("closure_time_s", "peak_recoil", "peak_recoil_time_s"):
            row[k] = fnum(res.get(k))
        for k in ("n_remodel", "steps", "newton_iterations", "cells"):
            row[k] = res.get(k)
        row["precondition_converged"] = res.get("precondition_converged")
        row["stop_reason"] = reason
        series = read_series(os.path.join(rd, "timeseries.csv"))
        post = [s for s in series if s["phase"] != "precondition"]
        row["A_rel_final"] = fnum(post[-1]["wound_area_rel"]) if post else None
        if res.get("completed") and res.get("closed"):
            row["outcome"] = "closed"
        elif res.get("completed") and reason.startswith("open: the wound reached"):
            row["outcome"] = "open at the rim"
        elif res.get("completed"):
            row["outcome"] = "open at t_end"
        elif reason.startswith("stopped:"):
            row["outcome"] = "numerical stop"
        elif reason == "interrupted":
            row["outcome"] = "interrupted"
        else:
            row["outcome"] = "error"
        if row["outcome"] == "numerical stop":
            m2 = STEP.search(reason)
            t = dt = cuts = None
            cause = reason[len("stopped:"):].strip()
            if m2:
                t, dt, cuts, cause = fnum(m2.group(1)), fnum(m2.group(2)), int(m2.group(3)), m2.group(4)
            tc = cfg.get("protocol", {}).get("recoil_duration", 240.0)
            if not post:
                phase = "ablation" if dt == 0.0 and series else "precondition"
            else:
                phase = "closure" if t is not None and t + 1e-9 >= tc else "recoil"
            last = series[-1] if series else None
            prev = series[-2] if len(series) > 1 else None
            row.update(stop_time_s=t, stop_dt_s=dt, stop_cuts=cuts, stop_phase=phase, stop_cause=cause)
            if last:
                row["A_rel_at_stop"] = fnum(last["wound_area_rel"])
                row["last_time_s"] = fnum(last["time_s"])
                row["last_newton"] = last["newton_iterations"]
                row["max_area_change_last"] = fnum(last["max_area_change"])
            if last and prev:
                row["remodel_before_stop"] = int(last["n_remodel"]) - int(prev["n_remodel"])
                row["max_area_change_prev"] = fnum(prev["max_area_change"])
                # Recorded steps since the last topology change (0: in the last step).
                k = len(series) - 1
                while k > 0 and series[k]["n_remodel"] == series[-1]["n_remodel"]:
                    k -= 1
                row["steps_since_remodel"] = len(series) - 2 - k if series[k]["n_remodel"] != series[-1]["n_remodel"] else ""
            # How far into the failing step the sub-steps got before the last one failed:
            # 0 = at once, from the state left by the previous step and its remodelling.
            start = fnum(res.get("precondition_time_s")) if phase == "precondition" else row.get("last_time_s")
            if t is not None and start is not None and phase != "ablation":
                row["stop_offset_s"] = t - start
            row["criterion"] = cause_class(cause)
            row["class"] = stop_class(phase, row.get("remodel_before_stop"), row.get("A_rel_at_stop"))
        rows.append(row)

cols = ["sweep", "index", "config", "outcome", "closure_time_s", "n_remodel", "peak_recoil",
        "peak_recoil_time_s", "steps", "newton_iterations", "wall_s", "cells",
        "precondition_converged", "A_rel_final", "stop_time_s", "stop_dt_s", "stop_cuts",
        "stop_phase", "stop_offset_s", "A_rel_at_stop", "remodel_before_stop", "max_area_change_prev",
        "max_area_change_last", "steps_since_remodel", "last_newton", "class", "criterion",
        "stop_reason", "dir"]
with open(os.path.join(out, "matrix.csv"), "w", newline="") as f:
    w = csv.DictWriter(f, cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})

outc = Counter(r["outcome"] for r in rows)
stops = [r for r in rows if r["outcome"] == "numerical stop"]
classes = Counter(r["class"] for r in stops)
criteria = Counter(r.get("criterion", "") for r in stops)
pairs = Counter((r["class"], r.get("criterion", "")) for r in stops)
walls = [r["wall_s"] for r in rows if r.get("wall_s") is not None]
slow = max((r for r in rows if r.get("wall_s") is not None), key=lambda r: r["wall_s"], default=None)


def md_cell(s):
    return str(s).replace("|", "\\|").replace("\n", " ")


lines = ["| # | sweep | configuration | outcome | closure (s) | N_remodel | peak recoil | steps | Newton it. | wall (s) | stop: t (s) (+ s into the step), phase, A/A_ab, ΔN_remodel before | stop class; criterion |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
for i, r in enumerate(rows, 1):
    stop = crit = ""
    if r["outcome"] == "numerical stop":
        stop = f"{fmt(r.get('stop_time_s'), '{:g}')} (+{fmt(r.get('stop_offset_s'), '{:g}')}), {r.get('stop_phase', '')}, {fmt(r.get('A_rel_at_stop'), '{:.3f}')}, {'+' + str(r['remodel_before_stop']) if r.get('remodel_before_stop') is not None else ''}"
        crit = f"{r['class']}; {r.get('stop_cause', '')}"
    elif r["outcome"] == "open at t_end":
        crit = f"A/A_ab at t_end = {fmt(r.get('A_rel_final'), '{:.3f}')}"
    elif r["outcome"] == "open at the rim":
        crit = f"A/A_ab when it reached the rim = {fmt(r.get('A_rel_final'), '{:.3f}')}"
    elif r["outcome"] in ("error", "sweep error", "interrupted"):
        crit = r.get("stop_reason", "")
    lines.append("| " + " | ".join(md_cell(x) for x in [
        i, r["sweep"], r.get("config", ""), r["outcome"], fmt(r.get("closure_time_s"), "{:g}"),
        r.get("n_remodel", "") if r.get("n_remodel") is not None else "",
        fmt(r.get("peak_recoil"), "{:.3f}"), r.get("steps", "") or "",
        r.get("newton_iterations", "") or "", fmt(r.get("wall_s"), "{:.1f}"), stop, crit]) + " |")
summary = [f"runs: {len(rows)}; " + ", ".join(f"{k}: {v}" for k, v in sorted(outc.items()))]
if walls:
    summary.append(f"wall time of the runs: {sum(walls):.1f} s in total; slowest {slow['wall_s']:.1f} s ({slow['sweep']} {slow.get('config', '')})")
if classes:
    summary.append("numerical stops by class: " + "; ".join(f"{k}: {v}" for k, v in classes.most_common()))
    summary.append("numerical stops by failing criterion: " + "; ".join(f"{k}: {v}" for k, v in criteria.most_common()))
    summary.append("class × criterion: " + "; ".join(f"{a} × {b}: {v}" for (a, b), v in sorted(pairs.items())))
    summary.append("classes: " + "; ".join(CLASSES[k] for k in CLASSES if k in classes))
with open(os.path.join(out, "matrix.md"), "w") as f:
    f.write("\n".join(lines) + "\n\n" + "\n\n".join(summary) + "\n")
sw_wall = sum(fnum(s.get("wall_s")) or 0.0 for s in sweeps)
sw_cpu = [fnum(s.get("cpu_s")) for s in sweeps]
summary.append(f"sweeps: {len(sweeps)}, {sw_wall:.1f} s wall in total"
               + (f", {sum(sw_cpu):.1f} s CPU (user + sys)" if all(c is not None for c in sw_cpu) else ""))
with open(os.path.join(out, "matrix.md"), "a") as f:
    f.write("\n" + summary[-1] + "\n")
print("\n".join(summary))
print(f"table: {os.path.join(out, 'matrix.md')}, {os.path.join(out, 'matrix.csv')}")
bad = outc.get("error", 0) + outc.get("sweep error", 0) + outc.get("interrupted", 0)
if bad:
    sys.exit(2)
sys.exit(1 if stops else 0)
PY
