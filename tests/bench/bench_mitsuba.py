#!/usr/bin/env python3
"""bench_mitsuba: mcstat-render and Mitsuba 3 side by side on the same Cornell box.

The benchmark's scene is the shared cornell-box (pbrt-v3): its triangle meshes, matte
materials, area light and perspective camera are converted here into a Mitsuba scene dict (PLY
files in a scratch directory), so both renderers see the same geometry. Matched settings:
256x256, 64 spp, a box pixel filter (each sample in one pixel, as mcstat's jittered samples),
mcstat --maxdepth D (bounces, pbrt-v3) against Mitsuba max_depth D + 1 (path segments), Russian
roulette off in both (mcstat's starts after bounce 3, so it never fires at D <= 4; Mitsuba's
rr_depth is set above max_depth).

Figures: samples per CPU second of the whole process (getrusage of the child for mcstat-render;
time.process_time around mi.render after a warm-up render for Mitsuba, so JIT compilation is not
counted), on one thread and on all online cores, in interleaved rounds (every configuration runs
once per round, in the same order), median over rounds; ratios are of medians from this one run.

The images must agree: the mean images of the rounds (each round has its own seed) are compared
in 16x16-pixel blocks against the noise predicted by mcstat's per-pixel variance (t0.var times
mcstat.scale squared); the comparison does not count when they disagree (exit status 1).

Mitsuba is a tool of this benchmark only. It is installed by this script into a virtual
environment under ~/.cache/mcstat/mitsuba-venv (pip: mitsuba, numpy); its llvm_ad_rgb variant
needs LLVM >= 16, so Debian's libllvm19 is installed with apt-get when absent and passed through
DRJIT_LIBLLVM_PATH. When Mitsuba cannot be installed the script says so and exits 77.

usage: bench_mitsuba.py [--render PATH/mcstat-render] [--scene SCENE.pbrt] [--rounds N]
                        [--spp N] [--res N] [--maxdepth D] [--layout NAME] [--variants a,b]
                        [--loops single,wave,wave-simd]
--loops runs mcstat once per integrator loop named (MCSTAT_RENDER_LOOP) in every round; an
entry LOOP@PATH runs that loop with another mcstat-render binary (an earlier build, for an A/B
in the same interleaved rounds).
Environment: MCSTAT_SHARED_DIR (default ../shared beside the checkout) for the scene.
"""
import argparse
import json
import os
import re
import resource
import shutil
import statistics
import struct
import subprocess
import sys
import tempfile
import time

PROG = "bench_mitsuba"
EXIT_SKIP = 77
VENV = os.path.expanduser("~/.cache/mcstat/mitsuba-venv")
PIP_PACKAGES = ["mitsuba", "numpy"]
LLVM_DEB = "libllvm19"
LLVM_LIB = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"
BLOCK = 16  # side of the comparison blocks, pixels
Z_LIMIT = 4.0  # largest |z| of a channel's image mean accepted
CHI2_LIMIT = 1.5  # largest block chi-square per degree of freedom accepted
RR_OFF = 1 << 20  # Mitsuba rr_depth beyond any max_depth used here
DEFAULT_SCENE = "scenes/cornell-box/scene.pbrt"
SEED_SPREAD = 0x9E3779B1  # odd multiplier spreading round numbers over 32 bits
SEED_MASK = 0xFFFFFFFF
FIXED = "mcstat-fixed"  # the 1-spp mcstat run that measures load, BVH build and EXR write
MCSTAT = "mcstat:"  # configuration name prefix of an mcstat run, followed by its loop


def die(msg, code=1):
    print(f"{PROG}: {msg}", file=sys.stderr)
    sys.exit(code)


# ---- the pbrt scene, as far as the Cornell box uses it -------------------------------------------

TOKEN = re.compile(r'"[^"]*"|\[|\]|[^\s\[\]"]+')


def pbrt_tokens(text):
    text = re.sub(r"#[^\n]*", "", text)
    return TOKEN.findall(text)


def pbrt_params(toks, i):
    """Parameter list after a directive: {name: (type, values)}; returns (params, next index)."""
    params = {}
    while i < len(toks) and toks[i].startswith('"'):
        decl = toks[i].strip('"').split()
        i += 1
        vals = []
        if toks[i] == "[":
            i += 1
            while toks[i] != "]":
                vals.append(toks[i].strip('"'))
                i += 1
            i += 1
        else:
            vals.append(toks[i].strip('"'))
            i += 1
        params[decl[1]] = (decl[0], vals)
    return params, i


def pbrt_load(path):
    """Camera, film, named materials and triangle meshes of a Cornell-box-like pbrt-v3 file."""
    toks = pbrt_tokens(open(path).read())
    sc = {"meshes": [], "materials": {}, "fov": None, "transform": None}
    i, material, area = 0, None, None
    stack = []
    while i < len(toks):
        d = toks[i]
        i += 1
        if d == "Transform":
            assert toks[i] == "["
            sc["transform"] = [float(v) for v in toks[i + 1:i + 17]]
            i += 18
        elif d == "AttributeBegin":
            stack.append((material, area))
        elif d == "AttributeEnd":
            material, area = stack.pop()
        elif d in ("WorldBegin", "WorldEnd"):
            pass
        elif d in ("Integrator", "Sampler", "PixelFilter", "Film", "Camera", "MakeNamedMaterial",
                   "NamedMaterial", "AreaLightSource", "Shape", "Material"):
            name = toks[i].strip('"')
            params, i = pbrt_params(toks, i + 1)
            if d == "Camera":
                if name != "perspective":
                    die(f"{path}: camera {name} not supported")
                sc["fov"] = float(params["fov"][1][0])
            elif d == "MakeNamedMaterial":
                if params["type"][1][0] != "matte":
                    die(f"{path}: material {name} is not matte")
                sc["materials"][name] = [float(v) for v in params["Kd"][1]]
            elif d == "NamedMaterial":
                material = name
            elif d == "AreaLightSource":
                area = [float(v) for v in params["L"][1]]
            elif d == "Shape":
                if name != "trianglemesh":
                    die(f"{path}: shape {name} not supported")
                sc["meshes"].append({
                    "P": [float(v) for v in params["P"][1]],
                    "indices": [int(v) for v in params["indices"][1]],
                    "N": [float(v) for v in params["N"][1]] if "N" in params else None,
                    "material": material, "emission": area})
            elif d == "Material":
                die(f"{path}: anonymous Material not supported")
        else:
            die(f"{path}: directive {d} not supported by the converter")
    if sc["fov"] is None or sc["transform"] is None:
        die(f"{path}: no perspective camera with a Transform")
    return sc


def ply_write(path, mesh):
    """Binary little-endian PLY with positions, normals when given, and triangles."""
    P, N, idx = mesh["P"], mesh["N"], mesh["indices"]
    nv, nf = len(P) // 3, len(idx) // 3
    head = ["ply", "format binary_little_endian 1.0", f"element vertex {nv}",
            "property float x", "property float y", "property float z"]
    if N:
        head += ["property float nx", "property float ny", "property float nz"]
    head += [f"element face {nf}", "property list uchar int vertex_indices", "end_header", ""]
    with open(path, "wb") as f:
        f.write("\n".join(head).encode())
        for v in range(nv):
            f.write(struct.pack("<3f", *P[3 * v:3 * v + 3]))
            if N:
                f.write(struct.pack("<3f", *N[3 * v:3 * v + 3]))
        for t in range(nf):
            f.write(struct.pack("<B3i", 3, *idx[3 * t:3 * t + 3]))


def camera_frame(tr):
    """Origin, forward and up of pbrt's world-to-camera Transform (16 values, column-major)."""
    # pbrt-v3 reads the 16 numbers transposed: m[r][c] = tr[4c + r].
    m = [[tr[4 * c + r] for c in range(4)] for r in range(4)]
    R = [row[:3] for row in m[:3]]
    t = [m[r][3] for r in range(3)]
    # Inverse of a rigid transform: origin = -R^T t; camera axes are R's rows.
    origin = [-sum(R[k][j] * t[k] for k in range(3)) for j in range(3)]
    return origin, R[2], R[1]


def mitsuba_dict(sc, res, spp, max_depth, scratch):
    origin, fwd, up = camera_frame(sc["transform"])
    target = [origin[j] + fwd[j] for j in range(3)]
    d = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": max_depth, "rr_depth": RR_OFF},
        "sensor": {
            "type": "perspective", "fov": sc["fov"], "fov_axis": "smaller",
            # Mitsuba's look_at gives the same image orientation as pbrt-v3's camera here
            # (checked: the red wall on the left in both).
            "to_world": {"lookat": (origin, target, up)},
            "sampler": {"type": "independent", "sample_count": spp},
            "film": {"type": "hdrfilm", "width": res, "height": res,
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
        },
    }
    for k, mesh in enumerate(sc["meshes"]):
        path = os.path.join(scratch, f"mesh{k}.ply")
        ply_write(path, mesh)
        kd = sc["materials"][mesh["material"]]
        shape = {"type": "ply", "filename": path, "face_normals": mesh["N"] is None,
                 # pbrt-v3's matte reflects on both sides of a surface; Mitsuba's diffuse on
                 # the normal's side only (the Cornell box's walls have outward normals).
                 "bsdf": {"type": "twosided", "bsdf": {
                     "type": "diffuse", "reflectance": {"type": "rgb", "value": kd}}}}
        if mesh["emission"]:
            shape["emitter"] = {"type": "area",
                                "radiance": {"type": "rgb", "value": mesh["emission"]}}
        d[f"mesh{k}"] = shape
    return d


# ---- the Mitsuba side (runs in the virtual environment) -----------------------------------------

def inner_mitsuba(args):
    """Child: load the dict, warm up, time one render; print JSON, write the image as .npy."""
    import numpy as np
    import mitsuba as mi
    import drjit as dr
    mi.set_variant(args.variant)
    dr.set_thread_count(args.threads)
    spec = json.load(open(args.dict_json))
    look = spec["sensor"]["to_world"]["lookat"]
    spec["sensor"]["to_world"] = mi.ScalarTransform4f().look_at(origin=look[0], target=look[1],
                                                                up=look[2])
    scene = mi.load_dict(spec)
    # Mitsuba offsets its per-pixel streams by the seed: nearby seeds give overlapping streams
    # (correlated rounds), so the round's seed is spread over 32 bits.
    seed = (args.seed * SEED_SPREAD) & SEED_MASK
    mi.render(scene, spp=args.spp, seed=seed ^ 1)  # warm-up: JIT, kernel cache
    dr.sync_thread()
    c0, w0 = time.process_time(), time.perf_counter()
    img = mi.render(scene, spp=args.spp, seed=seed)
    arr = np.array(img)  # forces evaluation
    dr.sync_thread()
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    np.save(args.out, arr[:, :, :3].astype(np.float64))
    print(json.dumps({"cpu": cpu, "wall": wall}))


def run_mitsuba(py, variant, threads, spec_path, seed, spp, out):
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=LLVM_LIB)
    cmd = [py, os.path.abspath(__file__), "--inner-mitsuba", "--variant", variant, "--threads",
           str(threads), "--dict-json", spec_path, "--seed", str(seed), "--spp", str(spp),
           "--out", out]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"mitsuba {variant}: exit {p.returncode}: {p.stderr.strip()[-400:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def split_loop(render, loop):
    """A --loops entry LOOP or LOOP@PATH: the loop name and the mcstat-render that runs it."""
    name, _, path = loop.partition("@")
    return name, path or render


def run_mcstat(render, scene, threads, seed, spp, res, maxdepth, layout, out, loop):
    loop, render = split_loop(render, loop)
    cmd = [render, scene, "-o", out, "--spp", str(spp), "--res", f"{res}x{res}", "--maxdepth",
           str(maxdepth), "--threads", str(threads), "--seed", str(seed), "--layout", layout, "-q"]
    env = dict(os.environ, MCSTAT_RENDER_LOOP=loop)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - w0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise RuntimeError(f"mcstat-render: exit {p.returncode}: {p.stderr.strip()}")
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"cpu": cpu, "wall": wall}


def read_mcstat(path):
    """Mean image (H, W, 3) and per-sample variance (H, W, 3) and n (H, W) of a statistics EXR."""
    import numpy as np
    import mitsuba as mi
    bmp = mi.Bitmap(path)
    names = [f.name for f in bmp.struct_()]
    arr = np.array(bmp, dtype=np.float64)
    meta = bmp.metadata()
    scale = float(meta["mcstat.scale"])

    def ch(name):
        return arr[:, :, names.index(name)]
    mean = np.stack([ch(c) for c in "RGB"], axis=2)
    var = np.stack([ch(f"t0.var.{c}") for c in "RGB"], axis=2) * scale * scale
    n = ch("n")
    return mean, var, n


def compare(mc_means, mc_var, mc_n, mi_means):
    """Block z-test of the two mean images against the noise mcstat's variance predicts."""
    import numpy as np
    a = np.mean(mc_means, axis=0)
    b = np.mean(mi_means, axis=0)
    k_a, k_b = len(mc_means), len(mi_means)
    n_tot = np.maximum(mc_n, 1.0)[:, :, None]  # samples per pixel over mcstat's rounds
    per_round = n_tot / k_a
    # Variance of a pixel's mean: the same estimator's per-sample variance for both renderers.
    v_pix = mc_var / n_tot + mc_var / (per_round * k_b)
    h, w, _ = a.shape
    hb, wb = h // BLOCK, w // BLOCK

    def blocks(x):
        return x[:hb * BLOCK, :wb * BLOCK].reshape(hb, BLOCK, wb, BLOCK, 3).sum(axis=(1, 3))
    npx = BLOCK * BLOCK
    da, db, vb = blocks(a) / npx, blocks(b) / npx, blocks(v_pix) / (npx * npx)
    ok = vb > 0
    z = (da - db)[ok] / np.sqrt(vb[ok])
    chi2 = float(np.mean(z * z))
    img_a, img_b = a.mean(axis=(0, 1)), b.mean(axis=(0, 1))
    img_se = np.sqrt(v_pix.sum(axis=(0, 1))) / (h * w)
    img_z = (img_a - img_b) / img_se
    # Mitsuba's own spread between rounds, against the predicted one (same estimator?).
    spread = None
    if k_b > 1:
        sb = np.var(np.stack([blocks(m) / npx for m in mi_means]), axis=0, ddof=1)
        pred = blocks(mc_var / per_round) / (npx * npx)
        spread = float(sb.sum() / pred.sum())
    return {"mcstat_mean": img_a.tolist(), "mitsuba_mean": img_b.tolist(),
            "z": img_z.tolist(), "block_chi2_per_dof": chi2, "blocks": int(z.size),
            "max_abs_block_z": float(np.max(np.abs(z))), "mitsuba_var_over_predicted": spread,
            "agree": bool(np.all(np.abs(img_z) < Z_LIMIT) and chi2 < CHI2_LIMIT)}


def inner_main(args):
    import numpy as np
    shared = os.environ.get("MCSTAT_SHARED_DIR") or os.path.normpath(
        os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "shared"))
    scene = args.scene or os.path.join(shared, DEFAULT_SCENE)
    if not os.path.isfile(scene):
        die(f"{scene}: scene not found (set MCSTAT_SHARED_DIR)", EXIT_SKIP)
    if not os.access(args.render, os.X_OK):
        die(f"{args.render}: not an executable mcstat-render")
    cores = os.cpu_count() or 1
    thread_counts = sorted({1, cores})
    variants = [v for v in args.variants.split(",") if v]
    if "llvm_ad_rgb" in variants and not os.path.exists(LLVM_LIB):
        print(f"{PROG}: {LLVM_LIB} absent: llvm_ad_rgb left out", file=sys.stderr)
        variants.remove("llvm_ad_rgb")
    scratch = tempfile.mkdtemp(prefix="bench_mitsuba.")
    try:
        sc = pbrt_load(scene)
        spec = mitsuba_dict(sc, args.res, args.spp, args.maxdepth + 1, scratch)
        spec_path = os.path.join(scratch, "scene.json")
        json.dump(spec, open(spec_path, "w"))
        # mcstat's process time includes the scene load, the BVH build and the EXR write,
        # which Mitsuba's timed render does not: a 1-spp run per round measures them.
        loops = [x for x in args.loops.split(",") if x]
        configs = [(MCSTAT + lp, t) for lp in loops for t in thread_counts] + [(FIXED, 1)] + \
                  [(v, t) for v in variants for t in thread_counts]
        times = {c: [] for c in configs}
        images = {v: [] for v in variants}
        mc_means, mc_var_sum, mc_n_sum = [], None, None
        samples = args.res * args.res * args.spp
        for rnd in range(args.rounds):
            seed = rnd + 1
            for name, t in configs:
                out = os.path.join(scratch, re.sub(r"[^A-Za-z0-9_.:-]", "_", f"{name}-{t}-{rnd}"))
                if name == FIXED:
                    r = run_mcstat(args.render, scene, t, seed, 1, args.res, args.maxdepth,
                                   args.layout, out + ".exr", loops[0])
                elif name.startswith(MCSTAT):
                    r = run_mcstat(args.render, scene, t, seed, args.spp, args.res,
                                   args.maxdepth, args.layout, out + ".exr", name[len(MCSTAT):])
                    if t == thread_counts[0] and name == MCSTAT + loops[0]:
                        mean, var, n = read_mcstat(out + ".exr")
                        mc_means.append(mean)
                        w = var * n[:, :, None]
                        mc_var_sum = w if mc_var_sum is None else mc_var_sum + w
                        mc_n_sum = n if mc_n_sum is None else mc_n_sum + n
                else:
                    r = run_mitsuba(sys.executable, name, t, spec_path, seed, args.spp,
                                    out + ".npy")
                    if t == thread_counts[0]:
                        images[name].append(np.load(out + ".npy"))
                times[(name, t)].append(r)
                if name == FIXED:
                    print(f"round {rnd + 1} {name:12s} {t} thread(s): {r['cpu']:.3f} CPU s")
                    continue
                print(f"round {rnd + 1} {name:12s} {t} thread(s): "
                      f"{samples / r['cpu'] / 1e6:6.3f} M samples/CPU s, "
                      f"{samples / r['wall'] / 1e6:6.3f} M/wall s", flush=True)
        mc_var = mc_var_sum / np.maximum(mc_n_sum, 1.0)[:, :, None]
        report(args, loops, configs, times, samples, variants, images, mc_means, mc_var,
               mc_n_sum)
        agree = [compare(mc_means, mc_var, mc_n_sum, images[v])["agree"] for v in variants]
        return 0 if all(agree) else 1
    finally:
        if not args.keep:
            shutil.rmtree(scratch, ignore_errors=True)
        else:
            print(f"kept {scratch}")


def report(args, loops, configs, times, samples, variants, images, mc_means, mc_var, mc_n):
    def med(c):
        return statistics.median(samples / r["cpu"] for r in times[c])
    print(f"\n{args.res}x{args.res}, {args.spp} spp, mcstat --maxdepth {args.maxdepth} "
          f"(Mitsuba max_depth {args.maxdepth + 1}), RR off, layout {args.layout}, "
          f"{args.rounds} interleaved rounds, load average {os.getloadavg()[0]:.1f}")
    print("median samples per CPU second (M):")
    fixed = statistics.median(r["cpu"] for r in times[(FIXED, 1)])
    threads = sorted({c[1] for c in configs})

    def med_render(lp, t):
        """mcstat's rate without the fixed costs (those of a 1-spp run, less its samples)."""
        cpu = statistics.median(r["cpu"] for r in times[(MCSTAT + lp, t)])
        return samples * (args.spp - 1) / args.spp / max(cpu - fixed, 1e-9)
    for c in configs:
        if c[0] != FIXED:
            print(f"  {c[0]:14s} {c[1]} thread(s): {med(c) / 1e6:6.3f}")
    print(f"  mcstat fixed costs (1-spp run: load, BVH, EXR write): {fixed:.3f} CPU s")
    for lp in loops:
        for t in threads:
            print(f"  {MCSTAT + lp} render only {t} thread(s): {med_render(lp, t) / 1e6:6.3f}")
    for lp in loops[1:]:
        for t in threads:
            print(f"  ratio {MCSTAT + lp} / {MCSTAT + loops[0]}, {t} thread(s): "
                  f"{med((MCSTAT + lp, t)) / med((MCSTAT + loops[0], t)):.3f}")
    for lp in loops:
        for v in variants:
            for t in threads:
                m = MCSTAT + lp
                print(f"  ratio {m} / {v}, {t} thread(s): {med((m, t)) / med((v, t)):.3f}"
                      f" (render only {med_render(lp, t) / med((v, t)):.3f})")
    for v in variants:
        cmp = compare(mc_means, mc_var, mc_n, images[v])
        print(f"images mcstat vs {v}: " + json.dumps(cmp))
        if not cmp["agree"]:
            print(f"{PROG}: the mean images of mcstat and {v} disagree: the comparison does "
                  "not count", file=sys.stderr)


# ---- set-up: the virtual environment and LLVM ---------------------------------------------------

def ensure_env():
    """Python of a venv with Mitsuba, or None (with a message) when it cannot be installed."""
    py = os.path.join(VENV, "bin", "python")
    if not os.path.exists(py):
        if subprocess.run([sys.executable, "-m", "venv", VENV]).returncode != 0:
            print(f"{PROG}: cannot create {VENV}", file=sys.stderr)
            return None
    if subprocess.run([py, "-c", "import mitsuba, numpy"], capture_output=True).returncode:
        if subprocess.run([py, "-m", "pip", "install", "-q"] + PIP_PACKAGES).returncode != 0:
            print(f"{PROG}: pip could not install {' '.join(PIP_PACKAGES)}", file=sys.stderr)
            return None
    if not os.path.exists(LLVM_LIB) and shutil.which("apt-get"):
        subprocess.run(["apt-get", "install", "-y", "-q", LLVM_DEB], capture_output=True)
    return py


def parse(argv):
    p = argparse.ArgumentParser(prog=PROG, description="mcstat-render against Mitsuba 3")
    p.add_argument("--render", default="build/bin/mcstat-render")
    p.add_argument("--scene", default=None)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--res", type=int, default=256)
    p.add_argument("--maxdepth", type=int, default=3)
    p.add_argument("--layout", default="mcl")
    p.add_argument("--variants", default="llvm_ad_rgb,scalar_rgb")
    p.add_argument("--loops", default="single",
                   help="mcstat integrator loops ($MCSTAT_RENDER_LOOP), each its own "
                        "configuration; the first one's images are compared")
    p.add_argument("--keep", action="store_true", help="keep the scratch directory")
    p.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--inner-mitsuba", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--variant", help=argparse.SUPPRESS)
    p.add_argument("--threads", type=int, help=argparse.SUPPRESS)
    p.add_argument("--dict-json", help=argparse.SUPPRESS)
    p.add_argument("--seed", type=int, default=1, help=argparse.SUPPRESS)
    p.add_argument("--out", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.rounds < 1 or a.spp < 1 or a.res < BLOCK or a.maxdepth < 1:
        p.error("--rounds, --spp, --maxdepth must be >= 1 and --res >= 16")
    return a


def main(argv):
    args = parse(argv)
    if args.inner_mitsuba:
        inner_mitsuba(args)
        return 0
    if args.inner:
        return inner_main(args)
    py = ensure_env()
    if py is None:
        print(f"{PROG}: Mitsuba 3 is not available: no comparison", file=sys.stderr)
        return EXIT_SKIP
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=LLVM_LIB)
    cmd = [py, os.path.abspath(__file__), "--inner"] + argv + ["--render",
                                                                 os.path.abspath(args.render)]
    return subprocess.run(cmd, env=env).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
