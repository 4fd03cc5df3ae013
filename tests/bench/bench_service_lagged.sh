#!/bin/sh
# bench_service_lagged.sh: the error of the lagged-budget schedule against the synchronous one
# at equal spp (RESULTS.md "Service"). One mcstatd and one `mcstat-worker --threads 2` on a Unix
# socket; for each seed, asm+mcl on the shipped Cornell box (tests/scenes/cornell-box, 256²)
# to MAX_SPP mean spp, synchronous and with --lagged-budget, measured against the shipped
# reference at every iteration (--eval-every 1); each job's convergence.csv goes to OUT, and a
# table of relMSE (noisy, denoised) per mean spp, per mode and seed, and the lagged/synchronous
# ratio of the seeds' mean, to stdout and OUT/summary.txt.
#
# usage: tests/bench/bench_service_lagged.sh OUT [MAX_SPP [SEEDS]]
#   MAX_SPP  mean spp each job stops at (default 256: 8 iterations of 32)
#   SEEDS    space-separated job seeds (default "1 2 3")
# Environment: BIN (default build/bin). Run from the repository root.
set -eu

if [ $# -lt 1 ]; then
    sed -n 2,13p "$0" >&2
    exit 2
fi
out=$1
max_spp=${2:-256}
seeds=${3:-"1 2 3"}
bin=${BIN:-build/bin}
scene=tests/scenes/cornell-box/scene.pbrt
ref=tests/scenes/cornell-box/reference.exr
missing=
for f in "$scene" "$ref" "$bin/mcstatd" "$bin/mcstat-worker" "$bin/mcstat"; do
    [ -e "$f" ] || missing="$missing $f"
done
[ -z "$missing" ] || { echo "bench_service_lagged.sh: absent:$missing" >&2; exit 1; }
mkdir -p "$out/state"
MCSTAT_CONNECT="unix:$out/state/mcstatd.sock"
export MCSTAT_CONNECT
rm -f "$out/state/mcstatd.sock"
# the daemon on its Unix socket only, one worker on both cores; both stop with this script
"$bin/mcstatd" --listen "" --unix "$out/state/mcstatd.sock" --state-dir "$out/state" \
    >"$out/mcstatd.log" 2>&1 &
pids=$!
trap 'kill $pids 2>/dev/null || true; wait 2>/dev/null || true' EXIT INT TERM
tries=0
until "$bin/mcstat" health >/dev/null 2>&1; do # answers once the socket listens
    tries=$((tries + 1))
    [ $tries -le 300 ] || { echo "bench_service_lagged.sh: no mcstatd (see $out/mcstatd.log)" >&2; exit 1; }
    sleep 0.2
done
"$bin/mcstat-worker" --connect "$MCSTAT_CONNECT" --threads 2 >"$out/worker.log" 2>&1 &
pids="$pids $!"

date -u "+start %Y-%m-%dT%H:%M:%SZ, load $(cut -d' ' -f1-3 /proc/loadavg)" | tee "$out/runs.txt"
for seed in $seeds; do
    for mode in sync lagged; do
        lag=
        [ "$mode" = lagged ] && lag=--lagged-budget
        # shellcheck disable=SC2086 # $lag is empty or one word
        id=$("$bin/mcstat" submit "$scene" --variant asm+mcl --spp "$max_spp" --seed "$seed" \
            --reference "$ref" --eval-every 1 $lag --wait 2>"$out/submit_${mode}_$seed.log")
        cp "$out/state/jobs/$id/convergence.csv" "$out/${mode}_$seed.csv"
        echo "$mode seed $seed: job $id, done $(date -u +%H:%M:%S), load" \
            "$(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$out/runs.txt"
    done
done

# convergence.csv: column 9 mean_spp, 11 relmse_noisy, 12 relmse_denoised, 2 wall_s
awk -F, -v seeds="$seeds" '
    FNR == 1 { split(FILENAME, p, "/"); name = p[length(p)]; sub(/\.csv$/, "", name)
               split(name, ms, "_"); mode = ms[1]; seed = ms[2]; next }
    { spp = sprintf("%.0f", $9); key = mode SUBSEP spp
      n[key]++; noisy[key] += $11; den[key] += $12; wall[key] += $2; have[spp] = 1
      cell[mode, seed, spp] = sprintf("%.4g/%.4g", $11, $12) }
    END {
        ns = split(seeds, s, " ")
        printf "%8s", "mean spp"
        for (i = 1; i <= ns; i++) printf "  %-19s  %-19s", "sync s" s[i], "lagged s" s[i]
        printf "  %-29s\n", "mean denoised: sync lagged ratio"
        m = 0; for (k in have) order[++m] = k + 0
        for (a = 1; a <= m; a++) for (b = a + 1; b <= m; b++)
            if (order[b] < order[a]) { t = order[a]; order[a] = order[b]; order[b] = t }
        for (a = 1; a <= m; a++) {
            spp = order[a]; printf "%8d", spp
            for (i = 1; i <= ns; i++)
                printf "  %-19s  %-19s", cell["sync", s[i], spp], cell["lagged", s[i], spp]
            ks = "sync" SUBSEP spp; kl = "lagged" SUBSEP spp
            if (n[ks] && n[kl])
                printf "  %.4g %.4g %.3f", den[ks] / n[ks], den[kl] / n[kl],
                       (den[kl] / n[kl]) / (den[ks] / n[ks])
            printf "\n"
        }
        print "(cells: relMSE noisy/denoised against tests/scenes/cornell-box/reference.exr)"
    }' "$out"/sync_*.csv "$out"/lagged_*.csv | tee "$out/summary.txt"
