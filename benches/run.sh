#!/usr/bin/env bash
# Run every benchmark and write reports/benchmarks.md: the machine, the date,
# the commands, each benchmark's own output (medians with their spread), and
# the targets of issues 8, 17 and 18 with whether they are met.
#
#   benches/run.sh
#
# Installs what the comparisons need: SciPy and numba (into
# target/scipy-venv, from PyPI), and Debian's libgsl-dev, against which it
# builds benches/gsl_model.c (into target/gsl_model).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/scipy-venv
if ! "$venv/bin/python" -c "import scipy, numpy, numba" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check scipy numpy numba
fi
export RIG_PYTHON="$PWD/$venv/bin/python"
if [ ! -f /usr/include/gsl/gsl_odeiv2.h ]; then
  sudo=$([ "$(id -u)" = 0 ] || echo sudo)
  $sudo apt-get install -y -q libgsl-dev >&2
fi
mkdir -p target
cc -O3 -march=native benches/gsl_model.c -lgsl -lgslcblas -lm -o target/gsl_model
export RIG_GSL_MODEL="$PWD/target/gsl_model"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
benches=(model model_vs_scipy link link_matrix campaign daemon ci accuracy sweep)
# RIG_BENCHES="model campaign" runs only those; the others are reported as
# not run this time.
if [ -n "${RIG_BENCHES:-}" ]; then
  read -r -a benches <<<"$RIG_BENCHES"
fi
for b in "${benches[@]}"; do
  echo "benches/run.sh: cargo bench --bench $b" >&2
  cargo bench --bench "$b" >"$out/$b.txt" 2>"$out/$b.err" || { cat "$out/$b.err" >&2; exit 1; }
done
summary() { grep -h "^SUMMARY" "$out"/*.txt | sed 's/^SUMMARY //'; }
value() { v=$(summary | tr ' ' '\n' | grep "^$1=" | head -1 | cut -d= -f2); echo "${v:-not run}"; }
verdict() { # value target direction(min|max)
  [ "$1" = "not run" ] && { echo "not run this time"; return; }
  awk -v v="$1" -v t="$2" -v d="$3" 'BEGIN { ok = (d == "min") ? (v >= t) : (v <= t); print ok ? "met" : "missed" }'
}
speedup=$(value model_speedup_vs_scipy)
vs_gsl=$(value model_vs_gsl)
vs_numba=$(value model_vs_numba)
robot_rate=$(value robot_s_per_wall_s)
battery=$(value battery_1000_wall_s)
within=$(value accuracy_share_within_1e-4_of_1us)
fraction=$(value readback_fraction_of_line)
wall=$(value paper_campaign_wall_s)
matrix=$(value link_matrix_all_cells_pass)
fill_clean=$(value link_matrix_min_fill_clean)
fill_drop=$(value link_matrix_min_fill_drop)
ci_wall=$(value ci_campaign_wall_s)
quiet=$(value compare_seed_pairs_quiet)
sweep_speedup=$(value sweep_two_shards_speedup)
sweep_vs_jobs=$(value sweep_two_shards_vs_jobs2)
sweep_ceiling=$(value machine_two_thread_ceiling)
sweep_copies=$(value sweep_two_copies_ceiling)
slurm_overhead=$(value slurm_overhead_per_task_s)
{
  echo "# Benchmarks"
  echo
  echo "Written by \`benches/run.sh\` on $(date -u +%Y-%m-%dT%H:%MZ)."
  echo
  echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(free -g | awk '/Mem:/ {print $2}') GiB; $(rustc --version); $(uname -sr)."
  echo
  echo "| target (issue 8) | measured | target | |"
  echo "|---|---|---|---|"
  echo "| model against SciPy solve_ivp at matched accuracy (slower of the two trials) | ${speedup}x faster | 50x | $(verdict "$speedup" 50 min) |"
  echo "| model against C with GSL (issue 18; the less favourable flick, median times) | ${vs_gsl}x | 1x | $(verdict "$vs_gsl" 1 min) |"
  echo "| model against SciPy odeint with a numba right-hand side (issue 18) | ${vs_numba}x faster | 10x | $(verdict "$vs_numba" 10 min) |"
  echo "| paper campaign, robot-seconds per wall second (issue 18, one job per core) | $robot_rate | 750 | $(verdict "$robot_rate" 750 min) |"
  echo "| 1000-trial open-loop battery, wall time (issue 18) | ${battery} s | 4 s | $(verdict "$battery" 4 max) |"
  echo "| paper campaign: share of trial values within 1e-4 of a 1 µs fixed-step run (issue 18) | $within | 1 | $(verdict "$within" 1 min) |"
  echo "| telemetry read-back, fraction of the serial line (lower of 57600 and 230400 baud) | $fraction | 0.9 | $(verdict "$fraction" 0.9 min) |"
  echo "| paper campaign, wall time on the emulated station | ${wall} s | 60 s | $(verdict "$wall" 60 max) |"
  if [ "$matrix" = "not run" ]; then
    echo "| link matrix (issue 14): every cell finishes every campaign with every sample, none corrupt, none twice | not run this time | yes | not run this time |"
  else
    echo "| link matrix (issue 14): every cell finishes every campaign with every sample, none corrupt, none twice | $([ "$matrix" = 1 ] && echo yes || echo no) | yes | $([ "$matrix" = 1 ] && echo met || echo missed) |"
  fi
  echo "| link matrix: read-back line fill without faults (lowest trial) | $fill_clean | 0.9 | $(verdict "$fill_clean" 0.9 min) |"
  echo "| link matrix: read-back line fill with 2 % of frames dropped (lowest trial) | $fill_drop | 0.6 | $(verdict "$fill_drop" 0.6 min) |"
  echo "| protocols/ci.toml (issue 17), wall time on the emulated station | ${ci_wall} s | 60 s | $(verdict "$ci_wall" 60 max) |"
  echo "| rig compare (issue 17): seed pairs of ci.toml with no significant difference | $quiet of 20 | 18 of 20 | $(verdict "$quiet" 18 min) |"
  echo "| sweep (issue 20): two local shards against one, 2 cores | ${sweep_speedup}x | close to 2x | (reported) |"
  echo "| sweep: this machine's ceiling (CPU-bound arithmetic, 2 threads against 1) | ${sweep_ceiling}x | | (reported) |"
  echo "| sweep: this workload's ceiling (two copies of the whole sweep at once against one) | ${sweep_copies}x | | (reported) |"
  echo "| sweep: two local shards against one shard with --jobs 2 | ${sweep_vs_jobs}x | | (reported) |"
  echo "| sweep: Slurm overhead per task (one-node cluster, 8 tasks) | ${slurm_overhead} s | | (reported) |"
  echo
  if [ "$(verdict "$vs_gsl" 1 min)" = missed ]; then
    echo "Where the model misses its target against C: on one flick GSL's best stepper is faster at the same accuracy. rig's step carries what the C right-hand side does not: seven components (the motor's work, and cos ψ and sin ψ carried to spare the trigonometry, beside the four of eq. 7) and eight event functions (both stops, stick and slip, the motor's two kinks) tested at every step, with each switch located and taken; the C code has no stops, no stick phase and takes the kinks by step rejection. See the model_vs_scipy output below for both flicks."
    echo
  fi
  if [ "$(verdict "$within" 1 min)" = missed ]; then
    echo "Where the accuracy target is missed, and why it cannot be met as stated: a fixed step takes each switch (a stop, a kink, stick or slip) at the end of the step it falls in, an error of the order of the step, and the firmware's closed loops act on whole sensor counts, so that error flips a count now and then and a trial's course with it. The fixed step's share of values within 1e-4 of the adaptive run at rtol 1e-11, by step (share@step): $(value fixed_vs_adaptive_1e-11 | tr '_' ' '). The adaptive runs at 1e-9 and 1e-11 are compared in the accuracy output below; the fixed run is the less accurate reference."
    echo
  fi
  for b in "${benches[@]}"; do
    echo "## cargo bench --bench $b"
    echo
    echo '```'
    grep -v "^SUMMARY" "$out/$b.txt" | grep -v "^\s*Running\|^\s*Finished\|^\s*Compiling"
    echo '```'
    echo
  done
} > reports/benchmarks.md
echo "benches/run.sh: wrote reports/benchmarks.md" >&2
