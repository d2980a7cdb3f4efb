#!/bin/bash
# Run DynAbs's AAAI23 suite (LAVA-LAB/DynAbs, run_experiments_AAAI23.sh) once per model, each
# run whole-process under /usr/bin/time -v, and collect the figures into measured.json.
#
#   benchmarks/dynabs_aaai23/run_dynabs.sh DYNABS_DIR PRISM_EXECUTABLE [RUN_NAME ...]
#
# DYNABS_DIR: a checkout of LAVA-LAB/DynAbs (tested at 617cc96), PRISM_EXECUTABLE: prism/bin/prism.
# Neither is part of this repository. Environment:
#   DYNABS_PYTHON  python with DynAbs's requirements (default DYNABS_DIR/../dynabs-venv/bin/python,
#                  else python3)
#   OUT            where logs go (default /tmp/dynabs_aaai23_runs)
#   TIMEOUT        seconds before a run is stopped (default 900: a stopped run is recorded so)
#   ITERATIONS     DynAbs's --iterations (default 1: one run per model; the script says 10)
#   DRONE_MC_ITER  DynAbs's --drone_mc_iter (default 100 = DynAbs's default)
#   DRONE_MC_STEP  DynAbs's --drone_mc_step (an int option; unset = DynAbs's default 0.2, i.e. 11
#                  deviation factors f = 0, 0.2, ..., 2; 1 gives f = 0, 1, 2)
# RUN_NAME: one of the names below (default: all, in the order of run_experiments_AAAI23.sh),
# optionally with a suffix _T<k> (e.g. building_15x25_T15): the same run with --timebound k.
# The arguments are those of run_experiments_AAAI23.sh with --iterations $ITERATIONS; the prism
# path is the one given here. The script passes no --timebound, so DynAbs checks the unbounded
# properties (F "reached" / F "failed"); the specification files' end_time (drone 12, building 15,
# anaesthesia 20) is not read by RunFile.py. Unbounded safety certifies 0 (measured), hence _T<k>.
set -u -f   # -f: the partitions [15,25] etc. are no globs
DYNABS=$(cd "$1" && pwd); PRISM=$2; shift 2
HERE=$(cd "$(dirname "$0")" && pwd)
PY=${DYNABS_PYTHON:-$( [ -x "$DYNABS/../dynabs-venv/bin/python" ] && echo "$DYNABS/../dynabs-venv/bin/python" || echo python3)}
OUT=${OUT:-/tmp/dynabs_aaai23_runs}; TIMEOUT=${TIMEOUT:-900}; IT=${ITERATIONS:-1}
MC=${DRONE_MC_ITER:-100}; MCSTEP=${DRONE_MC_STEP:+ --drone_mc_step $DRONE_MC_STEP}
mkdir -p "$OUT"
COMMON="--abstraction_type parameter --model_file AAAI23_models --prism_executable $PRISM --noise_samples 20000"
declare -A ARGS
ORDER=()
add() { ORDER+=("$1"); ARGS[$1]="$2"; }
add drone                    "--model drone --prism_java_memory 8"
add drone_par                "--model drone --prism_java_memory 8 --drone_par_uncertainty"
add drone_spring             "--model drone --prism_java_memory 8 --drone_spring"
add drone_spring_par         "--model drone --prism_java_memory 8 --drone_spring --drone_par_uncertainty"
add building_15x25           "--model building_temp --prism_java_memory 8 --bld_partition [15,25] --bld_target_size [[-.2,.2],[-.5,.5]]"
add building_25x35           "--model building_temp --prism_java_memory 8 --bld_partition [25,35] --bld_target_size [[-.1,.1],[-.3,.3]]"
add building_35x45           "--model building_temp --prism_java_memory 8 --bld_partition [35,45] --bld_target_size [[-.1,.1],[-.3,.3]]"
add building_50x70           "--model building_temp --prism_java_memory 8 --bld_partition [50,70] --bld_target_size [[-.05,.05],[-.15,.15]]"
add building_70x100          "--model building_temp --prism_java_memory 32 --bld_partition [70,100] --bld_target_size [[-.05,.05],[-.15,.15]]"
add building_par_15x25       "--model building_temp --prism_java_memory 8 --bld_par_uncertainty --bld_partition [15,25] --bld_target_size [[-.2,.2],[-.5,.5]]"
add building_par_25x35       "--model building_temp --prism_java_memory 8 --bld_par_uncertainty --bld_partition [25,35] --bld_target_size [[-.1,.1],[-.3,.3]]"
add building_par_35x45       "--model building_temp --prism_java_memory 8 --bld_par_uncertainty --bld_partition [35,45] --bld_target_size [[-.1,.1],[-.3,.3]]"
add building_par_50x70       "--model building_temp --prism_java_memory 8 --bld_par_uncertainty --bld_partition [50,70] --bld_target_size [[-.05,.05],[-.15,.15]]"
add building_par_70x100      "--model building_temp --prism_java_memory 32 --bld_par_uncertainty --bld_partition [70,100] --bld_target_size [[-.05,.05],[-.15,.15]]"
add anaesthesia_25x40x40     "--model anaesthesia_delivery --prism_java_memory 32 --drug_partition [25,40,40]"
[ $# -gt 0 ] && RUNS=("$@") || RUNS=("${ORDER[@]}")
COMMIT=$(git -C "$DYNABS" rev-parse HEAD 2>/dev/null || echo unknown)
for name in "${RUNS[@]}"; do
  base=${name%_T*}; tb=""; [ "$base" != "$name" ] && tb="--timebound ${name##*_T} "
  a=${ARGS[$base]:-}; [ -z "$a" ] && { echo "unknown run $name" >&2; exit 2; }
  extra="$tb--iterations $IT"; case $name in drone*) extra="$extra --drone_mc_iter $MC$MCSTEP";; esac
  cmd="python3 RunFile.py $COMMON $a $extra"
  marker="$OUT/$name.start"; touch "$marker"; sleep 1
  load0=$(cut -d' ' -f1 /proc/loadavg); t0=$(date -u +%FT%TZ)
  echo "[$t0] $name (load $load0): $cmd"
  ( cd "$DYNABS" && MPLBACKEND=Agg timeout --signal=INT --kill-after=30 "$TIMEOUT" \
      /usr/bin/time -v -o "$OUT/$name.time" "$PY" RunFile.py $COMMON $a $extra ) > "$OUT/$name.log" 2>&1
  rc=$?
  load1=$(cut -d' ' -f1 /proc/loadavg)
  model=$(echo "$a" | sed 's/.*--model \([^ ]*\).*/\1/')
  outdir=$(find "$DYNABS/output" -maxdepth 1 -name "Ab_${model}_*" -newer "$marker" -type d | sort | tail -1)
  echo "  exit $rc, load $load0 -> $load1, output ${outdir:-none}"
  "$PY" "$HERE/parse_dynabs.py" --name "$name" --command "$cmd" --commit "$COMMIT" --rc "$rc" \
      --timeout "$TIMEOUT" --start "$t0" --load "$load0" "$load1" --time-file "$OUT/$name.time" \
      --log "$OUT/$name.log" --outdir "${outdir:-}" --output-root "$DYNABS/output" --json "$HERE/measured.json"
done
