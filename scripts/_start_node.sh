# Sourced by start_<node>.sh after setting NODE (ROS node name) and MODULE (python -m target).
# usage: scripts/start_<node>.sh [SCENARIO | --params FILE] [--duration S] [--set K=V]... [--no-recorder]
#                                [--run-dir DIR] [-- ROS_ARGS...]
#   SCENARIO        generate the parameters from this scenario (default config/scenarios/paper_helix.yaml)
#   --params FILE   use this params file instead (e.g. a run directory's ros_params.yaml)
#   --no-recorder   do not wait for a uuv_recorder subscriber before publishing
#   --run-dir DIR   the recorder's run directory (start_recorder.sh; default runs/<name>-<timestamp>)
#   -- ROS_ARGS     extra ROS arguments, e.g. -- -p wait_for_peers:=false -r /uuv/measured_pose:=/my/pose
# The node joins the graph of UUV_ROS_DOMAIN_ID, else of ROS_DOMAIN_ID if set, else of the project's own
# domain 73 (not the default 0 every ROS 2 process shares); discovery stays on localhost unless
# ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise. The scenario is validated before the node starts (exit 2
# on a rejection); the generated parameters live in a private temporary directory removed on exit.
# Exit code: the node's (0 completed, 1 failed, 2 rejected, 3 stopped by a runtime guard, 130 interrupted).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/_ros_env.sh"

scenario="" params="" run_dir=""
gen=()
ros=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        --params) params="${2:?--params needs a file}"; shift 2 ;;
        --duration) gen+=(--duration "${2:?--duration needs seconds}"); shift 2 ;;
        --set) gen+=(--set "${2:?--set needs KEY=VALUE}"); shift 2 ;;
        --no-recorder) gen+=(--no-recorder); shift ;;
        --run-dir) run_dir="${2:?--run-dir needs a directory}"; shift 2 ;;
        --) shift; ros=("$@"); break ;;
        -h | --help) sed -n '2,10p' "$ROOT/scripts/_start_node.sh" | sed "s/^# \{0,1\}//; s/<node>/${NODE#uuv_}/"; exit 0 ;;
        -*) echo "error: unknown option '$1' (see --help)" >&2; exit 2 ;;
        *) scenario="$1"; shift ;;
    esac
done

uuv_python
uuv_ros_env
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-73}"
if [[ -z "$params" ]]; then
    scenario="${scenario:-$ROOT/config/scenarios/paper_helix.yaml}"
    if [[ "$NODE" == uuv_recorder ]]; then
        name="$(basename "$scenario" .yaml)"
        run_dir="${run_dir:-$ROOT/runs/$name-$(date +%Y%m%d-%H%M%S)}"
        gen+=(--run-dir "$("$PY" -c 'import os, sys; print(os.path.abspath(sys.argv[1]))' "$run_dir")")
    fi
    tmpdir="$(mktemp -d "${TMPDIR:-/tmp}/$NODE-params.XXXXXX")"
    trap 'rm -rf -- "$tmpdir"' EXIT
    params="$tmpdir/params.yaml"
    "$PY" -m uuv_sim.ros_params "$scenario" --out "$params" "${gen[@]}" || exit 2
elif [[ ! -r "$params" ]]; then
    echo "error: --params '$params': no such readable file" >&2
    exit 2
fi
echo "$NODE: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, parameters $params" >&2
"$PY" -m "$MODULE" --ros-args --params-file "$params" "${ros[@]}" &
child=$!
trap 'kill -INT "$child" 2>/dev/null || true' INT
trap 'kill -TERM "$child" 2>/dev/null || true' TERM
rc=0
while :; do  # a trapped signal interrupts `wait`: forward it and wait again until the node has exited
    wait "$child" && rc=0 || rc=$?
    kill -0 "$child" 2>/dev/null || break
done
exit "$rc"
