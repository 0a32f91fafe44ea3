#!/usr/bin/env bash
# Run a scenario through the real ROS 2 graph: the plant, reference, observer and controller nodes and the
# recorder, each a separate process, on a private ROS_DOMAIN_ID with localhost-only discovery.
#
# usage: scripts/run.sh [SCENARIO] [--out DIR] [--overwrite] [--duration S] [--set KEY=VALUE]... [--executor E]
#   SCENARIO       scenario YAML (default: config/scenarios/paper_helix.yaml)
#   --out DIR      run directory to create (default: runs/<scenario name>-<timestamp>)
#   --overwrite    replace DIR if it is an earlier run directory (never anything else)
#   --duration S   override sim.duration (s of sim time)
#   --set K=V      override any scenario key (VALUE as YAML), e.g. --set controller.A=[1,1,1]
#   --executor E   rclpy executor of every node (default: events)
#   --step-timeout S   wall-clock s an input may be missing before the run fails (default 10)
#   --trace        every process writes its per-step receive/publish times to DIR/logs/trace_<node>.csv
#                  (for bench/measure.py graph --trace: the per-hop latency breakdown)
# The scenario is validated (schema, feasibility (5), DIR) before anything is written or started. It leaves
# DIR/run.yaml, DIR/bag/ (rosbag2, MCAP), DIR/metrics.json, DIR/figures/, DIR/ros_params.yaml and DIR/logs/
# (one log per process), and prints the real-time factor. Exit codes: 0 completed; 1 a node failed (the
# reason is in run.yaml and the logs); 2 the scenario or the options were rejected (nothing written); 3 a
# runtime guard stopped the run (pitch guard, divergence detector; the run directory is complete);
# 130 / 143 SIGINT / SIGTERM (every process stopped, the bag finalized). If the recorder itself dies (SIGKILL)
# the bag is recovered up to its last chunk on disk (uuv-bag recover; the damaged one kept as bag.unfinalized/).
# Environment: UUV_ROS_DOMAIN_ID, UUV_RUN_PYTHON (see scripts/_ros_env.sh).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_ros_env.sh"

die() { printf 'run.sh: error: %s\n' "$*" >&2; exit 2; }
say() { printf 'run.sh: %s\n' "$*"; }

scenario="" out="" duration="" executor="" step_timeout="10" overwrite="" trace=""
sets=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        --out) out="${2:?--out needs a directory}"; shift 2 ;;
        --overwrite) overwrite="--overwrite"; shift ;;
        --trace) trace=1; shift ;;
        --duration) duration="${2:?--duration needs seconds}"; shift 2 ;;
        --set) sets+=(--set "${2:?--set needs KEY=VALUE}"); shift 2 ;;
        --executor) executor="${2:?--executor needs events or single}"; shift 2 ;;
        --step-timeout) step_timeout="${2:?--step-timeout needs seconds}"; shift 2 ;;
        -h | --help) sed -n '2,22p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
        -*) die "unknown option '$1' (see --help)" ;;
        *) [[ -z "$scenario" ]] || die "one scenario only (got '$scenario' and '$1')"; scenario="$1"; shift ;;
    esac
done
scenario="${scenario:-$ROOT/config/scenarios/paper_helix.yaml}"
[[ -f "$scenario" ]] || die "scenario '$scenario' not found"
[[ "$step_timeout" =~ ^[0-9]+(\.[0-9]+)?$ && ! "$step_timeout" =~ ^0+(\.0+)?$ ]] \
    || die "--step-timeout '$step_timeout': expected a number of seconds > 0"

uuv_python
uuv_ros_env
export ROS_DOMAIN_ID="${UUV_ROS_DOMAIN_ID:-$(( ($$ % 90) + 110 ))}"  # private: away from the default 0

name="$("$PY" -c 'import sys, yaml; print(yaml.safe_load(open(sys.argv[1]))["name"])' "$scenario" 2>/dev/null \
    || basename "$scenario" .yaml)"
out="${out:-$ROOT/runs/$name-$(date +%Y%m%d-%H%M%S)}"
out="$("$PY" -c 'import os, sys; print(os.path.abspath(sys.argv[1]))' "$out")"

# validate everything (scenario, feasibility (5), the run directory) before writing or starting anything
args=("$scenario" --run-dir "$out" --step-timeout "$step_timeout" $overwrite "${sets[@]}")
[[ -n "$duration" ]] && args+=(--duration "$duration")
[[ -n "$executor" ]] && args+=(--executor "$executor")
[[ -n "$trace" ]] && args+=(--trace-dir "$out/logs")
params="$("$PY" -m uuv_sim.ros_params "${args[@]}")" || die "rejected (nothing was written or started)"
if [[ -n "$overwrite" && -e "$out" ]]; then
    say "replacing the earlier run directory $out"
    rm -rf -- "$out"  # uuv_sim.ros_params checked that it is a run directory (run.yaml) or empty
fi
mkdir -p "$out/logs"
printf '%s\n' "$params" >"$out/ros_params.yaml"
export ROS_LOG_DIR="$out/logs/ros"  # rcl's own log files stay in the run directory

# --- start every process; stop them all on exit ---------------------------------------------------
declare -A pids=()
stop_all() {  # SIGINT to every live process; after a grace period SIGTERM, then SIGKILL
    local sig name alive waited limit
    for sig in INT TERM KILL; do
        alive=()
        for name in "${!pids[@]}"; do
            if kill -0 "${pids[$name]}" 2>/dev/null; then alive+=("$name"); kill "-$sig" "${pids[$name]}" 2>/dev/null || true; fi
        done
        [[ ${#alive[@]} -gt 0 ]] || return 0
        say "stopping ${alive[*]} (SIG$sig)"
        # the recorder finalizes the bag, then writes metrics.json and figures/: give it longer
        limit=100
        [[ " ${alive[*]} " == *" uuv_recorder "* && $sig == INT ]] && limit=1200
        for (( waited = 0; waited < limit; waited++ )); do
            local any=0
            for name in "${alive[@]}"; do kill -0 "${pids[$name]}" 2>/dev/null && any=1; done
            [[ $any -eq 1 ]] || break
            sleep 0.1
        done
    done
}
recover_if_needed() {  # the recorder died (e.g. SIGKILL) before finalizing the bag: keep every chunk on disk
    [[ -d "$out/bag" && ! -f "$out/bag/metadata.yaml" ]] || return 0
    say "the recorder ended without finalizing the bag: recovering it (uuv-bag recover)"
    "$PY" -c 'import sys; from uuv_sim.cli import bag_main; sys.exit(bag_main(["recover", sys.argv[1]]))' "$out" \
        || say "the bag could not be recovered (see above); the damaged bag is $out/bag"
}
on_signal() {
    say "interrupted (SIG$1): stopping every process; the recorder finalizes the bag"
    stop_all
    recover_if_needed
    exit "$2"
}
trap stop_all EXIT
trap 'on_signal INT 130' INT
trap 'on_signal TERM 143' TERM

start() {  # start NAME MODULE, in its own session: a Ctrl-C reaches it once, forwarded by stop_all
    setsid "$PY" -m "$2" --ros-args --params-file "$out/ros_params.yaml" >"$out/logs/$1.log" 2>&1 </dev/null &
    pids[$1]=$!
}

say "ROS_DOMAIN_ID=$ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE; run directory $out"
start uuv_recorder uuv_sim.recorder
start uuv_controller uuv_controller
start uuv_observer uuv_observer
start uuv_reference uuv_reference
start uuv_plant uuv_plant
t0=$SECONDS

declare -A rcs=()
wait_for() {  # wait_for NAME TIMEOUT_S: rcs[NAME] = exit code of the process (124 if still running)
    local name=$1 limit=$2 start=$SECONDS
    while kill -0 "${pids[$name]}" 2>/dev/null; do
        if (( SECONDS - start > limit )); then rcs[$name]=124; return; fi
        sleep 0.1
    done
    local rc=0
    wait "${pids[$name]}" || rc=$?
    rcs[$name]=$rc
}

# the plant ends the run: on its last step, when a runtime guard fires (exit 3) or when it diagnoses a stall
# (exit 1); it announces the end on /uuv/status, so the other nodes and the recorder finish by themselves
rc=0
wait "${pids[uuv_plant]}" || rc=$?  # a trapped INT/TERM interrupts the wait and runs on_signal
rcs[uuv_plant]=$rc
for name in uuv_controller uuv_observer uuv_reference; do wait_for "$name" 15; done
case ${rcs[uuv_plant]} in
    0 | 1 | 3) wait_for uuv_recorder 600 ;;  # the plant announced the end: the recorder closes once all is in
    *) say "uuv_plant exited with code ${rcs[uuv_plant]} without announcing the end of the run; the recorder" \
           "closes the bag when the graph goes quiet"
       wait_for uuv_recorder $(( ${step_timeout%.*} + 30 ))
       if [[ ${rcs[uuv_recorder]} -eq 124 ]]; then
           kill -INT "${pids[uuv_recorder]}" 2>/dev/null || true
           wait_for uuv_recorder 600
       fi ;;
esac
stop_all

recover_if_needed

status=0
case ${rcs[uuv_plant]} in 0) ;; 3) status=3 ;; *) status=1 ;; esac
for name in uuv_plant uuv_reference uuv_observer uuv_controller uuv_recorder; do
    if [[ ${rcs[$name]} -ne 0 ]]; then
        [[ $status -eq 0 || ( ${rcs[$name]} -ne 3 && $status -eq 3 ) ]] && status=1
        say "$name exited with code ${rcs[$name]}; the end of $out/logs/$name.log:"
        tail -n 5 "$out/logs/$name.log" | sed 's/^/    /'
    fi
done
reason="$("$PY" -c 'import sys, yaml; print((yaml.safe_load(open(sys.argv[1])).get("run") or {}).get("stop_reason") or "")' \
    "$out/run.yaml" 2>/dev/null || true)"
case "$reason" in
    "") ;;
    running*) say "the recorder did not finish the run directory (see its log); the bag may not be finalized" ;;
    *"uuv-bag recover"*) say "the run is incomplete: $reason" ;;
    *) say "the run ended early: $reason" ;;
esac
summary="$(grep -hoE '[0-9]+ steps, .*real-time factor [0-9.na]+' "$out/logs/uuv_plant.log" | tail -n 1 || true)"
say "uuv_plant: ${summary:-no summary (see $out/logs/uuv_plant.log)}"
say "wall-clock time of the whole run, process start-up included: $(( SECONDS - t0 )) s"
say "run directory: $out"
say "  run.yaml:     $out/run.yaml"
say "  bag:          $out/bag (rosbag2, MCAP)"
if [[ -f "$out/metrics.json" ]]; then say "  metrics.json: $out/metrics.json"; else say "  metrics.json: missing"; status=1; fi
if [[ -d "$out/figures" ]]; then say "  figures:      $out/figures ($(ls "$out/figures" | wc -l) PNGs)"; else say "  figures:      missing"; status=1; fi
say "  logs:         $out/logs"
exit $status
