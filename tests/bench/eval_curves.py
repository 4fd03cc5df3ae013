#!/usr/bin/env python3
"""Equal-sample summary of eval_curves.sh's jobs, beside mcstat compare's wall-time table.

usage: eval_curves.py OUT [--spp 64,256,1024] [--reference REF.exr [--mcstat BIN]]

Reads OUT/*/convergence.csv (every fetched job) and prints, per job: the denoised relMSE at
the given mean spp (the measured row nearest in log spp, within 5 %), the wall time of its
last row, and the mean spp at which it first reaches the target, the final noisy relMSE of
the uniform noisy job (interpolated in log-log between the rows around the crossing); then
its last relMSE over uniform mcl's at the same mean spp and at the same wall time (mcl's
curve interpolated in log-log at the job's last wall time, per-iteration overhead included;
beyond mcl's last row extrapolated along its last segment, marked "*"). Mean
spp is the load-independent axis: on a shared machine one job's wall time can be twice
another's for the same samples. The OIDN images are not here (one image per job: see
mcstat compare's table).

The error less the reference's own noise: a finite reference adds its own variance to every
measured error (README "Outputs"), which biases ratios of good estimates toward 1. Where
convergence.csv has relmse_*_less_ref columns, or --reference names a statistics EXR (its own
relMSE then comes from `mcstat metrics --json REF REF`, and is subtracted from every row: the
term does not depend on the test image), a second table gives the same columns on the
corrected relMSE. Both tables end with "/mcl load-corrected": the equal-wall ratio with both jobs' render time
taken equal (same samples), the job's time scaled by (1 + its overhead/render) over
(1 + mcl's), overhead = denoise + checkpoint + merge seconds, and mcl's relMSE read at that
many more spp along its curve (past its last row: extrapolated, "*").
"""
import argparse
import csv
import glob
import math
import os
import subprocess
import sys

SPP_TOL = 0.05  # relative distance of a row's spp from the asked spp
REACH_TOL = 1e-6  # the noisy job's float32 image against its own double relMSE


def rows(path, ref_relmse=None):
    """(mean spp, wall s, denoised relMSE, noisy relMSE) of every measured row: plain, and
    less the reference's noise (None when neither the file nor ref_relmse gives it)."""
    plain, less = [], []
    with open(path) as f:
        for r in csv.DictReader(f):
            if r["relmse_denoised"] in ("", None):
                continue
            p = (float(r["mean_spp"]), float(r["wall_s"]), float(r["relmse_denoised"]),
                 float(r["relmse_noisy"]))
            plain.append(p)
            if r.get("relmse_denoised_less_ref") not in ("", None):
                less.append(p[:2] + (float(r["relmse_denoised_less_ref"]),
                                     float(r["relmse_noisy_less_ref"])))
            elif ref_relmse is not None:
                less.append(p[:2] + (p[2] - ref_relmse, p[3] - ref_relmse))
    return plain, (less if len(less) == len(plain) and less else None)


def overhead_ratio(path):
    """(denoise + checkpoint + merge) over render seconds, summed over the job's rows."""
    over = render = 0.0
    with open(path) as f:
        for r in csv.DictReader(f):
            over += float(r["denoise_s"]) + float(r["checkpoint_s"]) + float(r["merge_s"])
            render += float(r["render_s"])
    return over / render if render > 0 else 0.0


def reference_relmse(ref, mcstat):
    """The reference's own relMSE from its variances (None for a plain RGB reference)."""
    out = subprocess.run([mcstat, "metrics", "--json", ref, ref], check=True,
                         capture_output=True, text=True).stdout
    for part in out.strip().strip("{}").split(","):
        k, _, v = part.partition(":")
        if k.strip().strip('"') == "ref_relmse":
            return float(v)
    return None


def at_spp(rs, spp):
    best = min(rs, key=lambda r: abs(math.log(r[0] / spp)), default=None)
    if best is None or abs(best[0] - spp) > SPP_TOL * spp:
        return None
    return best[2]


def spp_at_target(rs, target):
    """First mean spp where relMSE ≤ target, log-log interpolated; None if never."""
    prev = None
    for r in rs:
        if r[2] <= target * (1 + REACH_TOL):
            if prev is None or prev[2] <= 0 or r[2] <= 0:
                return r[0]
            t = (math.log(prev[2]) - math.log(target)) / (math.log(prev[2]) - math.log(r[2]))
            return math.exp(math.log(prev[0]) + t * (math.log(r[0]) - math.log(prev[0])))
        prev = r
    return None


def loglog(xs, ys, x):
    """y at x on the log-log polyline through (xs, ys), extended along its end segments;
    (y, 1 when extrapolated)."""
    pts = [(math.log(a), math.log(b)) for a, b in zip(xs, ys) if a > 0 and b > 0]
    if len(pts) < 2:
        return None, 0
    lx = math.log(x)
    i = next((k for k in range(1, len(pts)) if pts[k][0] >= lx), len(pts) - 1)
    (x0, y0), (x1, y1) = pts[i - 1], pts[i]
    y = y0 + (lx - x0) * (y1 - y0) / (x1 - x0) if x1 != x0 else y1
    slack = math.log1p(SPP_TOL)  # a budget's rounding misses the last row's spp a little
    return math.exp(y), int(lx > pts[-1][0] + slack or lx < pts[0][0] - slack)


def versus_mcl(rs, mcl, time_factor=None):
    """Last relMSE over uniform mcl's at equal mean spp and at equal wall time (strings);
    with time_factor also at the load-corrected equal wall time (mcl at spp·factor)."""
    if not mcl or not rs:
        return ["-", "-"] + (["-"] if time_factor else [])
    spp, wall, err = rs[-1][0], rs[-1][1], rs[-1][2]
    at_n, ext_n = loglog([r[0] for r in mcl], [r[2] for r in mcl], spp)
    at_t, ext_t = loglog([r[1] for r in mcl], [r[2] for r in mcl], wall)
    cells = ["-" if at_n is None else "%.3f%s" % (err / at_n, "*" * ext_n),
             "-" if at_t is None else "%.3f%s" % (err / at_t, "*" * ext_t)]
    if time_factor:
        at_c, ext_c = loglog([r[0] for r in mcl], [r[2] for r in mcl], spp * time_factor)
        cells.append("-" if at_c is None else "%.3f%s" % (err / at_c, "*" * ext_c))
    return cells


def table(jobs, spps, target, factors=None):
    """One markdown table of jobs {name: rows}; factors: the load-corrected time factors."""
    head = (["job"] + ["relMSE@%g" % s for s in spps] +
            ["wall s (last)", "spp@target", "/mcl equal spp", "/mcl equal wall"] +
            (["/mcl load-corrected"] if factors else []))
    print("| " + " | ".join(head) + " |")
    print("| --- " * len(head) + "|")
    for name, rs in jobs.items():
        if not rs:
            continue
        cells = [name]
        for s in spps:
            v = at_spp(rs, s)
            cells.append("-" if v is None else "%.3g" % v)
        reach = None if target is None else spp_at_target(rs, target)
        cells += ["%.1f" % rs[-1][1],
                  "-" if target is None else "never" if reach is None else "%.0f" % reach]
        cells += versus_mcl(rs, jobs.get("mcl"), factors.get(name) if factors else None)
        print("| " + " | ".join(cells) + " |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("--spp", default="64,256,1024")
    ap.add_argument("--reference", help="the jobs' reference EXR (its variances, if any)")
    ap.add_argument("--mcstat", default="build/bin/mcstat")
    a = ap.parse_args()
    spps = [float(s) for s in a.spp.split(",")]
    own = reference_relmse(a.reference, a.mcstat) if a.reference else None
    jobs, less, ratio = {}, {}, {}
    for p in sorted(glob.glob(os.path.join(a.out, "*", "convergence.csv"))):
        name = os.path.basename(os.path.dirname(p))
        if not name.startswith("oidn_"):
            jobs[name], less[name] = rows(p, own)
            ratio[name] = overhead_ratio(p)
    if not any(jobs.values()):
        sys.exit("eval_curves.py: %s has no measured job" % a.out)
    target = None  # without the uniform noisy job (METHODS without noisy): no target column
    if jobs.get("noisy"):
        target = jobs["noisy"][-1][3]
        print("target relMSE %.4g (uniform noisy at %.0f spp)" % (target, jobs["noisy"][-1][0]))
    factors = {n: (1 + ratio[n]) / (1 + ratio["mcl"]) for n in jobs if "mcl" in ratio}
    table(jobs, spps, target, factors)
    if not all(less.values()):
        print("(no relMSE less the reference's noise: %s)" %
              ("the reference carries no variances" if a.reference else
               "convergence.csv has no *_less_ref columns; give --reference"))
        return 0
    own_txt = "%.4g" % own if own is not None else "from convergence.csv"
    print("\nless the reference's own noise (its relMSE %s):" % own_txt)
    ltarget = less["noisy"][-1][3] if less.get("noisy") else None
    if ltarget is not None:
        print("target relMSE %.4g (uniform noisy at %.0f spp)" % (ltarget, less["noisy"][-1][0]))
    table(less, spps, ltarget, factors)
    return 0


if __name__ == "__main__":
    sys.exit(main())
