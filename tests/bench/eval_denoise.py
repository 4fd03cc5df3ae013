#!/usr/bin/env python3
"""eval_denoise.py: the denoiser's quality table over the shared scenes (lib/DENOISE.md "Guard").

For each scene and test spp: a reference render (REF_MULT x the largest test spp, another seed,
cached under --cache, never in the repository), one test render in the mt5 layout (it serves
every main variant), `mcstat denoise` with each variant and the guard on and off, and per image:
relMSE and SMAPE (the definitions of lib/mcs_metrics.h), the share of the squared relative
error carried by the worst 0.1 % of pixels, and the count of pixels whose squared error
exceeds 10x their expected noisy error sigma^2/n (sigma^2 from the reference's own t0.var,
n the test spp, floored at (1e-6 x the reference)^2 for float rounding). A denoised image newer
than its test render and the denoiser binary is reused. The noisy image is the first row of
every block.

Needs numpy and openexr (Python); it installs them with pip into a venv under --cache and
re-runs itself there. Exit 77 when they cannot be had, 1 when a render or denoise fails.
--oidn adds Intel Open Image Denoise (PyPI pyoidn, RT filter, HDR, albedo + normal guides from
the test render) as rows "oidn"; when pyoidn cannot be installed the table says so.

--ref-dir DIR[,DIR...] takes references made elsewhere (for example by `mcstat reference`):
DIR/<scene>-<res>-<spp>.exr, any statistics EXR with R, G, B and t0.var (lambda = 1); the
largest spp found is used, and a test spp whose REF_MULT x exceeds it is left out (said on
stderr). A scene without one there gets a rendered, cached reference as before.

  tests/bench/eval_denoise.py --bin build/bin [--scenes cornell-box,veach-mis] [--spp 4,16]
      [--res 128] [--variants mcl,statmc,m,mc,moon,mt5] [--cache build/eval-cache] [--oidn]
      [--ref-dir /work/refs]
"""
import argparse
import os
import subprocess
import sys
import time

# ../shared/scenes beside the checkout (DESIGN.md), or $MCSTAT_SHARED_DIR/scenes as for the tests.
SCENES_DIR = os.path.normpath(os.path.join(
    os.environ.get("MCSTAT_SHARED_DIR",
                   os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..",
                                "shared")), "scenes"))
SCENE_FILES = {  # scene directory -> its pbrt file
    "cornell-box": "scene.pbrt",
    "veach-mis": "scene.pbrt",
    "veach-bidir": "scene.pbrt",
    "classroom": "scene.pbrt",
    "caustic-glass": "glass.pbrt",
    "teapot": "scene.pbrt",
    "staircase": "scene.pbrt",
    "textured-sphere-envmap": "f10-1ac.pbrt",
}
REF_MULT = 16  # reference spp over the largest test spp (the issue: at least 16x)
REF_SEED = 7  # the reference's seed; test renders use seed 1
TEST_SEED = 1
RELMSE_EPS = 0.01  # lib/mcs_metrics.h MCS_METRICS_RELMSE_EPS
SMAPE_EPS = 0.01  # lib/mcs_metrics.h MCS_METRICS_SMAPE_EPS
WORST_SHARE = 0.001  # the worst 0.1 % of pixels
NOISE_FACTOR = 10.0  # "squared error above 10x the expected noisy error"
# Floor of the expected error, relative to the reference: pixels of constant radiance (emitters
# seen directly) have sigma^2 = 0 and a denoised value that differs from the reference by float
# rounding (~1e-7 relative) only; without the floor they were most of the count (veach-mis).
ROUNDING_FLOOR = 1e-6
PIP_PACKAGES = ["numpy", "openexr"]
OIDN_PACKAGE = "pyoidn"
EXIT_SKIP = 77


def venv_python(cache):
    return os.path.join(cache, "venv", "bin", "python3")


def ensure_deps(cache):
    """Re-run inside a venv that has numpy and openexr; exit 77 when that fails."""
    try:
        import numpy  # noqa: F401
        import OpenEXR  # noqa: F401
        return
    except ImportError:
        pass
    py = venv_python(cache)
    if os.environ.get("EVAL_DENOISE_IN_VENV"):
        print("eval_denoise: numpy/openexr missing in the venv", file=sys.stderr)
        sys.exit(EXIT_SKIP)
    try:
        if not os.path.exists(py):
            subprocess.run([sys.executable, "-m", "venv", os.path.join(cache, "venv")], check=True)
        subprocess.run([py, "-m", "pip", "install", "-q"] + PIP_PACKAGES, check=True)
    except (subprocess.CalledProcessError, OSError) as e:
        print(f"eval_denoise: cannot install {PIP_PACKAGES}: {e}", file=sys.stderr)
        sys.exit(EXIT_SKIP)
    env = dict(os.environ, EVAL_DENOISE_IN_VENV="1")
    sys.exit(subprocess.run([py] + sys.argv, env=env).returncode)


def oidn_module(cache):
    """pyoidn, installed into the venv on first use; None when it cannot be had."""
    try:
        import pyoidn
        return pyoidn
    except ImportError:
        pass
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", OIDN_PACKAGE])
    if r.returncode != 0:
        return None
    try:
        import pyoidn
        return pyoidn
    except ImportError:
        return None


def oidn_image(oidn, test):
    """OIDN's RT filter on the test render's noisy mean, with its albedo and normal."""
    import numpy as np
    (noisy, albedo), _ = read_rgb(test, ["Albedo."])
    import OpenEXR
    with OpenEXR.File(test, separate_channels=True) as f:
        ch = f.channels()
        normal = np.stack([ch["N." + c].pixels for c in "XYZ"], axis=-1)
    f32 = np.float32
    return oidn.denoise(noisy.astype(f32), albedo.astype(f32), normal.astype(f32),
                        hdr=True).astype(np.float64)


def run(cmd):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        print(f"eval_denoise: failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr}", file=sys.stderr)
        sys.exit(1)


def render(args, scene, spp, seed, layout, out):
    if os.path.exists(out):
        return
    path = os.path.join(SCENES_DIR, scene, SCENE_FILES[scene])
    tmp = out + ".tmp.exr"
    run([os.path.join(args.bin, "mcstat-render"), path, "--spp", str(spp), "--seed", str(seed),
         "--res", f"{args.res}x{args.res}", "--layout", layout, "-q", "-o", tmp])
    os.replace(tmp, out)


def fresh(out, inputs):
    """True when out exists and is newer than every input (a cached denoise result)."""
    if not os.path.exists(out):
        return False
    t = os.path.getmtime(out)
    return all(os.path.getmtime(os.path.realpath(i)) < t for i in inputs)


def read_rgb(path, extra=()):
    """R, G, B (H x W x 3, float64) and the named extra RGB layers, plus the header."""
    import numpy as np
    import OpenEXR
    with OpenEXR.File(path, separate_channels=True) as f:
        ch = f.channels()
        def layer(prefix):
            return np.stack([ch[prefix + c].pixels.astype(np.float64) for c in "RGB"], axis=-1)
        out = [layer("")] + [layer(p) for p in extra]
        return out, dict(f.header())


def metrics(x, ref, sigma2_over_n):
    import numpy as np
    x = np.where(np.isfinite(x).all(axis=-1, keepdims=True), x, 0.0)
    d2 = (x - ref) ** 2
    rel = d2 / (ref * ref + RELMSE_EPS)
    relmse = rel.mean()
    smape = (np.abs(x - ref) / (np.abs(x) + np.abs(ref) + SMAPE_EPS)).mean()
    per_px = rel.sum(axis=-1).ravel()
    k = max(1, int(round(WORST_SHARE * per_px.size)))
    worst = np.sort(per_px)[-k:].sum() / max(per_px.sum(), 1e-300)
    expected = np.maximum(sigma2_over_n, (ROUNDING_FLOOR * ref) ** 2).sum(axis=-1)
    over = int((d2.sum(axis=-1) > NOISE_FACTOR * expected).sum())
    return relmse, smape, worst, over


def given_reference(args, scene):
    """(spp, path) of the largest <scene>-<res>-<spp>.exr in --ref-dir, or None."""
    best = None
    prefix = f"{scene}-{args.res}-"
    for d in (args.ref_dir.split(",") if args.ref_dir else []):
        for name in (os.listdir(d) if os.path.isdir(d) else []):
            spp = name[len(prefix):-len(".exr")]
            if name.startswith(prefix) and name.endswith(".exr") and spp.isdigit():
                if best is None or int(spp) > best[0]:
                    best = (int(spp), os.path.join(d, name))
    return best


def evaluate(args, scene):
    spps = [int(s) for s in args.spp.split(",")]
    cache = os.path.join(args.cache, f"{scene}-{args.res}")
    os.makedirs(cache, exist_ok=True)
    t0 = time.time()
    given = given_reference(args, scene)
    if given:
        ref_spp, ref_path = given
        left = [s for s in spps if REF_MULT * s > ref_spp]
        spps = [s for s in spps if REF_MULT * s <= ref_spp]
        if left:
            print(f"# {scene}: {left} spp left out (reference {ref_spp} spp < {REF_MULT}x)",
                  file=sys.stderr)
    else:
        ref_spp = REF_MULT * max(spps)
        ref_path = os.path.join(cache, f"ref-{ref_spp}spp-s{REF_SEED}.exr")
        render(args, scene, ref_spp, REF_SEED, "mcl", ref_path)
    (ref, var), hdr = read_rgb(ref_path, ["t0.var."])
    import numpy as np
    scale = float(np.asarray(hdr.get("mcstat.scale", 1.0), dtype=np.float64).ravel()[0])
    sigma2 = var * scale * scale  # t0.var is s^2 / scale^2 (lib/EXR_SCHEMA.md)
    rows = []
    for spp in spps:
        test = os.path.join(cache, f"test-{spp}spp-s{TEST_SEED}-mt5.exr")
        render(args, scene, spp, TEST_SEED, "mt5", test)
        (noisy,), _ = read_rgb(test)
        s2n = sigma2 / spp
        rows.append((scene, ref_spp, spp, "noisy", "-") + metrics(noisy, ref, s2n))
        for v in args.variants.split(","):
            for guard in ("on", "off"):
                if v == "moon" and guard == "off":
                    continue  # Moon has no guard: off is on
                out = os.path.join(cache, f"out-{spp}-{v}-{guard}.exr")
                denoise = os.path.join(args.bin, "mcstat-denoise")
                if not fresh(out, [test, denoise]):  # else: cached, newer than both
                    run([denoise, test, "-v", v, "--guard", guard, "--no-variance",
                         "--log-level", "error", "-o", out])
                (img,), _ = read_rgb(out)
                rows.append((scene, ref_spp, spp, v, guard) + metrics(img, ref, s2n))
        if args.oidn_mod:
            rows.append((scene, ref_spp, spp, "oidn", "-") +
                        metrics(oidn_image(args.oidn_mod, test), ref, s2n))
    print(f"# {scene}: {args.res}^2, reference {ref_spp} spp ({ref_path}) "
          f"({time.time() - t0:.0f} s)", file=sys.stderr)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default="build/bin")
    ap.add_argument("--scenes", default="cornell-box,veach-mis,veach-bidir")
    ap.add_argument("--spp", default="4,16")
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--variants", default="mcl,statmc,m,mc,moon,mt5")
    ap.add_argument("--cache", default="build/eval-cache")
    ap.add_argument("--oidn", action="store_true", help="add OIDN rows (pip pyoidn)")
    ap.add_argument("--ref-dir", default="",
                    help="comma-separated directories of <scene>-<res>-<spp>.exr references")
    args = ap.parse_args()
    os.makedirs(args.cache, exist_ok=True)
    ensure_deps(os.path.abspath(args.cache))
    args.oidn_mod = oidn_module(args.cache) if args.oidn else None
    if args.oidn and not args.oidn_mod:
        print(f"OIDN: absent ({OIDN_PACKAGE} could not be installed); no oidn rows")
    for s in args.scenes.split(","):
        if s not in SCENE_FILES:
            print(f"eval_denoise: unknown scene '{s}' (known: {', '.join(SCENE_FILES)})",
                  file=sys.stderr)
            return 2
    print("| scene | ref spp | spp | variant | guard | relMSE | SMAPE | worst 0.1 % share "
          "| px > 10x noise |")
    print("|---|---|---|---|---|---|---|---|---|")
    for s in args.scenes.split(","):
        for r in evaluate(args, s):
            print("| %s | %d | %d | %s | %s | %.5g | %.4f | %.3f | %d |" % r, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
