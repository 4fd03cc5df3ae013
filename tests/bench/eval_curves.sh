#!/bin/sh
# eval_curves.sh: error against run time of every method on one scene (RESULTS.md "Error
# against time"), through the service: one mcstatd and one `mcstat-worker --threads 2` on a
# Unix socket, one job per method run to MAX_SPP mean spp with the reference (convergence.csv
# then has relMSE at every written image), each fetched; OIDN (oidn_compare.py) on the final
# uniform noisy and mcl jobs and on short mcl jobs at OIDN_SPP (default "4 16 64 256"); then
# one `mcstat compare` of every job and OIDN image: OUT/compare.{png,svg,dat}, the table on
# stdout and in OUT/compare.txt; last, eval_curves.py's equal-sample table (OUT/summary.txt),
# whose mean-spp axis does not depend on the machine's load.
#
# usage: tests/bench/eval_curves.sh SCENE.pbrt REF.exr OUT [MAX_SPP [RES [METHODS]]]
#   REF.exr   a reference made once by `mcstat reference SCENE --res RES --seed 7 ...`
#             (kept out of the repository), e.g.
#             mcstat reference ../shared/scenes/veach-mis/scene.pbrt -o REF.exr --spp 8192 --res 128x128 --seed 7
#   MAX_SPP   mean spp each job stops at (default 1024)
#   RES       film side (default 128)
#   METHODS   space-separated variants (default "noisy mcl asm+mcl statmc m mc"), run in order:
#             when time runs out, the jobs already fetched are what compare reads
# Environment: BIN (default build/bin), OIDN_VENV (default build/oidn-venv), SEED (default 1),
# OIDN_SPP, EVAL_EVERY (uniform jobs' --eval-every, default 1).
# Run from the repository root. Wall times depend on the machine's load: note it beside them.
set -eu

if [ $# -lt 3 ]; then
    sed -n 2,20p "$0" >&2
    exit 2
fi
scene=$1
ref=$2
out=$3
max_spp=${4:-1024}
res=${5:-128}
methods=${6:-"noisy mcl asm+mcl statmc m mc"}
bin=${BIN:-build/bin}
venv=${OIDN_VENV:-build/oidn-venv}
seed=${SEED:-1}

for f in "$scene" "$ref" "$bin/mcstatd" "$bin/mcstat-worker" "$bin/mcstat"; do
    if [ ! -e "$f" ]; then
        echo "eval_curves.sh: $f is absent" >&2
        exit 1
    fi
done
mkdir -p "$out/state"
sock="$out/state/mcstatd.sock"
rm -f "$sock"
MCSTAT_CONNECT="unix:$sock"
export MCSTAT_CONNECT

"$bin/mcstatd" --listen "" --unix "$sock" --state-dir "$out/state" >"$out/mcstatd.log" 2>&1 &
daemon=$!
worker=
stop() {
    if [ -n "$worker" ]; then kill "$worker" 2>/dev/null || true; fi
    kill "$daemon" 2>/dev/null || true
    wait 2>/dev/null || true
}
trap stop EXIT INT TERM
i=0
while [ ! -S "$sock" ]; do
    i=$((i + 1))
    if [ $i -gt 600 ] || ! kill -0 "$daemon" 2>/dev/null; then
        echo "eval_curves.sh: mcstatd did not start (see $out/mcstatd.log)" >&2
        exit 1
    fi
    sleep 0.1
done
"$bin/mcstat-worker" --connect "unix:$sock" --threads 2 >"$out/worker.log" 2>&1 &
worker=$!

date -u "+start %Y-%m-%dT%H:%M:%SZ, load $(cut -d' ' -f1-3 /proc/loadavg)" | tee "$out/runs.txt"
dirs=
for v in $methods; do
    d="$out/$(echo "$v" | tr -c 'a-z0-9\n' '_')"
    # uniform jobs measured at every iteration (4, 8, ..., 2^k spp: a mean pass each, ~0.1 s
    # at 128²); adaptive ones where their images are written (32·2^k spp)
    case $v in asm+* | asn+*) every= ;; *) every="--eval-every ${EVAL_EVERY:-1}" ;; esac
    # shellcheck disable=SC2086 # $every is empty or two words
    id=$("$bin/mcstat" submit "$scene" --variant "$v" --spp "$max_spp" --res "${res}x$res" \
        --seed "$seed" --reference "$ref" $every --wait 2>"$out/submit_$v.log")
    "$bin/mcstat" fetch "$id" -o "$d" >/dev/null
    echo "$v job $id -> $d, done $(date -u +%H:%M:%S), load $(cut -d' ' -f1-3 /proc/loadavg)" |
        tee -a "$out/runs.txt"
    dirs="$dirs $d"
done

# OIDN on uniform jobs: the final noisy (no guides: its layout has no G-buffer) and mcl
# (albedo + normal guides) jobs, and short mcl jobs at OIDN_SPP for OIDN's own curve.
oidn_dirs=
for v in noisy mcl; do
    [ -d "$out/$v" ] && oidn_dirs="$oidn_dirs $out/$v"
done
for n in ${OIDN_SPP:-4 16 64 256}; do
    d="$out/oidn_mcl_$n"
    id=$("$bin/mcstat" submit "$scene" --variant mcl --spp "$n" --res "${res}x$res" \
        --seed "$seed" --reference "$ref" --wait 2>"$out/submit_oidn_$n.log")
    "$bin/mcstat" fetch "$id" -o "$d" >/dev/null
    oidn_dirs="$oidn_dirs $d"
done
# shellcheck disable=SC2086 # word splitting of the directory lists is intended
python3 tests/bench/oidn_compare.py $oidn_dirs --reference "$ref" -o "$out/oidn" \
    --mcstat "$bin/mcstat" --venv "$venv" >"$out/oidn.txt" 2>&1 || true
cat "$out/oidn.txt"
# The images OIDN wrote, with their costs, beside every job in one compare.
images=$(awk '/^oidn_compare: .* compare / && index($0, " --image ") {
    i = index($0, " --image "); r = index($0, " --reference ")
    print substr($0, i + 1, r - i - 1) }' "$out/oidn.txt")
# shellcheck disable=SC2086
"$bin/mcstat" compare $dirs $images --reference "$ref" -o "$out/compare" | tee "$out/compare.txt"
# The equal-sample table (mean spp: the load-independent axis) beside compare's wall-time one.
python3 tests/bench/eval_curves.py "$out" --reference "$ref" --mcstat "$bin/mcstat" |
    tee "$out/summary.txt"
