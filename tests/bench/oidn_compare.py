#!/usr/bin/env python3
"""OIDN on the uniform renders of mcstat jobs, in the same table as the jobs (mcstat compare).

usage: oidn_compare.py DIR... --reference REF.exr [-o PREFIX] [--mcstat PATH] [--venv DIR]

Each DIR holds a finished uniform job's outputs (`mcstat fetch ID -o DIR`: stats.exr or
statistics.exr with the noisy mean as its default layer and the Albedo and N layers, and
convergence.csv). The script runs OIDN's RT filter (hdr, albedo and normal guides) on each,
writes DIR/oidn.exr, and charges it the job's wall time (last convergence.csv row) plus the
OIDN seconds measured here. It then runs `mcstat compare DIR... --image DIR/oidn.exr
--label oidn-<spp>spp --time S ...` so OIDN lands in the jobs' table and plot.

OIDN is a tool of this script only (no mcstat binary links it): pyoidn, numpy and OpenEXR are
installed by pip into a virtual environment (default build/oidn-venv) when absent. A missing
OIDN (no network, no wheel for this machine) is reported and the script exits 0 with the
table of the jobs alone.
"""
import argparse
import csv
import os
import subprocess
import sys
import time
import venv

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
PIP_PACKAGES = ["numpy", "OpenEXR", "pyoidn"]
STATS_NAMES = ["stats.exr", "statistics.exr"]


def in_venv(venv_dir):
    """Re-run this script under the venv's python, creating it and installing packages."""
    py = os.path.join(venv_dir, "bin", "python")
    if os.path.realpath(sys.prefix) == os.path.realpath(venv_dir):
        return None
    if not os.path.exists(py):
        venv.EnvBuilder(with_pip=True).create(venv_dir)
    probe = subprocess.run([py, "-c", "import numpy, OpenEXR, pyoidn"], capture_output=True)
    if probe.returncode != 0:
        pip = subprocess.run([py, "-m", "pip", "install", "-q"] + PIP_PACKAGES)
        if pip.returncode != 0:
            return "pip could not install " + " ".join(PIP_PACKAGES)
    os.execv(py, [py] + sys.argv)
    return None  # not reached


def read_exr(path):
    import numpy as np
    import OpenEXR

    with OpenEXR.File(path, separate_channels=True) as f:
        ch = f.channels()

        def stack(names):
            return np.ascontiguousarray(
                np.stack([ch[n].pixels for n in names], axis=-1).astype(np.float32))

        def guide(names):  # a layout without G-buffer features (noisy) has no guides
            return stack(names) if all(n in ch for n in names) else None

        return (stack(["R", "G", "B"]), guide(["Albedo.R", "Albedo.G", "Albedo.B"]),
                guide(["N.X", "N.Y", "N.Z"]))


def write_exr(path, rgb):
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    tmp = path + ".tmp"
    with OpenEXR.File(header, {"RGB": rgb}) as f:
        f.write(tmp)
    os.replace(tmp, path)  # atomic: a reader never sees half a file


def oidn(color, albedo, normal):
    """Denoised color and the seconds the filter took (device creation excluded)."""
    import numpy as np
    import pyoidn

    out = np.zeros_like(color)
    dev = pyoidn.Device()
    dev.commit()
    flt = pyoidn.Filter(dev, "RT")
    flt.set_image(pyoidn.OIDN_IMAGE_COLOR, color, pyoidn.OIDN_FORMAT_FLOAT3)
    if albedo is not None:
        flt.set_image(pyoidn.OIDN_IMAGE_ALBEDO, albedo, pyoidn.OIDN_FORMAT_FLOAT3)
        if normal is not None:  # OIDN takes a normal guide only beside an albedo guide
            flt.set_image(pyoidn.OIDN_IMAGE_NORMAL, normal, pyoidn.OIDN_FORMAT_FLOAT3)
    flt.set_image(pyoidn.OIDN_IMAGE_OUTPUT, out, pyoidn.OIDN_FORMAT_FLOAT3)
    flt.set_bool("hdr", True)
    t0 = time.perf_counter()
    flt.commit()
    flt.execute()
    seconds = time.perf_counter() - t0
    return out, seconds


def job_cost(d):
    """(wall seconds, mean spp) of the job's last convergence.csv row."""
    with open(os.path.join(d, "convergence.csv")) as f:
        rows = list(csv.DictReader(f))
    return float(rows[-1]["wall_s"]), float(rows[-1]["mean_spp"])


def stats_path(d):
    for n in STATS_NAMES:
        if os.path.exists(os.path.join(d, n)):
            return os.path.join(d, n)
    sys.exit("oidn_compare: %s holds none of %s" % (d, ", ".join(STATS_NAMES)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--reference", required=True)
    ap.add_argument("-o", "--out", default=None, help="mcstat compare's -o PREFIX")
    ap.add_argument("--mcstat", default=os.path.join(ROOT, "build", "bin", "mcstat"))
    ap.add_argument("--venv", default=os.path.join(ROOT, "build", "oidn-venv"))
    a = ap.parse_args()
    why = in_venv(a.venv)
    images = []
    if why:
        print("oidn_compare: OIDN missing (%s): the table holds the jobs only" % why)
    else:
        for d in a.dirs:
            color, albedo, normal = read_exr(stats_path(d))
            den, s = oidn(color, albedo, normal)
            path = os.path.join(d, "oidn.exr")
            write_exr(path, den)
            wall, spp = job_cost(d)
            guides = "" if albedo is not None else "-noguides"
            print("oidn_compare: %s: OIDN%s %.3f s on %.0f spp (job %.2f s)"
                  % (d, guides, s, spp, wall))
            images += ["--image", path, "--label", "oidn%s-%.0fspp" % (guides, spp), "--time",
                       "%.6f" % (wall + s)]
    cmd = [a.mcstat, "compare"] + a.dirs + images + ["--reference", a.reference]
    if a.out:
        cmd += ["-o", a.out]
    print("oidn_compare: " + " ".join(cmd))
    return subprocess.run(cmd).returncode


if __name__ == "__main__":
    sys.exit(main())
