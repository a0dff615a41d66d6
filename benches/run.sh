#!/usr/bin/env bash
# Run every benchmark and write reports/benchmarks.md: the machine, the date,
# the commands, each benchmark's own output (medians with their spread), and
# the targets of issue 8 with whether they are met.
#
#   benches/run.sh
#
# Installs SciPy (into target/scipy-venv, from PyPI) for the model comparison.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/scipy-venv
if ! "$venv/bin/python" -c "import scipy, numpy" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check scipy numpy
fi
export RIG_PYTHON="$PWD/$venv/bin/python"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
benches=(model model_vs_scipy link link_matrix campaign daemon ci)
for b in "${benches[@]}"; do
  echo "benches/run.sh: cargo bench --bench $b" >&2
  cargo bench --bench "$b" >"$out/$b.txt" 2>"$out/$b.err" || { cat "$out/$b.err" >&2; exit 1; }
done
summary() { grep -h "^SUMMARY" "$out"/*.txt | sed 's/^SUMMARY //'; }
value() { summary | tr ' ' '\n' | grep "^$1=" | head -1 | cut -d= -f2; }
verdict() { # value target direction(min|max)
  awk -v v="$1" -v t="$2" -v d="$3" 'BEGIN { ok = (d == "min") ? (v >= t) : (v <= t); print ok ? "met" : "missed" }'
}
speedup=$(value model_speedup_vs_scipy)
fraction=$(value readback_fraction_of_line)
wall=$(value paper_campaign_wall_s)
matrix=$(value link_matrix_all_cells_pass)
fill_clean=$(value link_matrix_min_fill_clean)
fill_drop=$(value link_matrix_min_fill_drop)
ci_wall=$(value ci_campaign_wall_s)
quiet=$(value compare_seed_pairs_quiet)
{
  echo "# Benchmarks"
  echo
  echo "Written by \`benches/run.sh\` on $(date -u +%Y-%m-%dT%H:%MZ)."
  echo
  echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(free -g | awk '/Mem:/ {print $2}') GiB; $(rustc --version); $(uname -sr)."
  echo
  echo "| target (issue 8) | measured | target | |"
  echo "|---|---|---|---|"
  echo "| model against SciPy at matched accuracy (slower of the two trials) | ${speedup}x faster | 50x | $(verdict "$speedup" 50 min) |"
  echo "| telemetry read-back, fraction of the serial line (lower of 57600 and 230400 baud) | $fraction | 0.9 | $(verdict "$fraction" 0.9 min) |"
  echo "| paper campaign, wall time on the emulated station | ${wall} s | 60 s | $(verdict "$wall" 60 max) |"
  echo "| link matrix (issue 14): every cell finishes every campaign with every sample, none corrupt, none twice | $([ "$matrix" = 1 ] && echo yes || echo no) | yes | $([ "$matrix" = 1 ] && echo met || echo missed) |"
  echo "| link matrix: read-back line fill without faults (lowest trial) | $fill_clean | 0.9 | $(verdict "$fill_clean" 0.9 min) |"
  echo "| link matrix: read-back line fill with 2 % of frames dropped (lowest trial) | $fill_drop | 0.6 | $(verdict "$fill_drop" 0.6 min) |"
  echo "| protocols/ci.toml (issue 17), wall time on the emulated station | ${ci_wall} s | 60 s | $(verdict "$ci_wall" 60 max) |"
  echo "| rig compare (issue 17): seed pairs of ci.toml with no significant difference | $quiet of 20 | 18 of 20 | $(verdict "$quiet" 18 min) |"
  echo
  if [ "$(verdict "$speedup" 50 min)" = missed ]; then
    echo "Where the model misses its target: rig integrates with fixed-step RK4 at about 100 ns a step (four sin/cos a step dominate), and needs a 250 µs step to stay within 1e-6 of its own 1 µs result on the friction trial (the motor's kink and the stick-to-slide switch at the start cost accuracy), where SciPy's adaptive 8th-order DOP853 takes few, large steps on the smooth sliding motion. On the free-fall trial rig runs at a 500 µs step and the ratio is higher. See the model_vs_scipy output below."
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
