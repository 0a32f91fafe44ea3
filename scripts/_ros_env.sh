# Sourced by run.sh and start_*.sh: the interpreter and the ROS 2 environment of the graph.
#   UUV_RUN_PYTHON=/path/to/python   use this interpreter (with the deps installed) instead of the repo's
#                                    .venv; the packages are then taken from src/ through PYTHONPATH
#   UUV_ROS_DOMAIN_ID=N              the ROS_DOMAIN_ID of the graph (default: run.sh picks a private one)
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

uuv_python() {
    if [[ -n "${UUV_RUN_PYTHON:-}" ]]; then
        PY="$UUV_RUN_PYTHON"
        local p
        for p in uuv_common uuv_plant uuv_reference uuv_observer uuv_controller uuv_sim; do
            PYTHONPATH="$ROOT/src/$p${PYTHONPATH:+:$PYTHONPATH}"
        done
        export PYTHONPATH
    else
        # first use: create .venv (cheap when it is up to date)
        bash "$ROOT/scripts/setup.sh" >&2 || { echo "error: scripts/setup.sh failed" >&2; exit 1; }
        PY="$ROOT/.venv/bin/python"
    fi
}

uuv_ros_env() {
    # localhost-only discovery unless the caller chose otherwise (a real vehicle on a network)
    export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
    unset ROS_LOCALHOST_ONLY
    if [[ -n "${UUV_ROS_DOMAIN_ID:-}" ]]; then export ROS_DOMAIN_ID="$UUV_ROS_DOMAIN_ID"; fi
}
