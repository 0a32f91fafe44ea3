#!/usr/bin/env bash
# Create or update the repo's virtual environment .venv (CPython 3.11):
#   - the pinned runtime and test requirements of the root pyproject.toml (ROS 2 Jazzy from PyPI,
#     colcon, pytest, ruff, mypy, ...), and
#   - every package under src/ in editable mode,
# all in one pip resolver call. Cheap on rerun: a stamp in .venv records a hash of everything that
# decides what gets installed, and nothing is done while it matches.
#
# usage: scripts/setup.sh [--force]
#   --force       reinstall even if the stamp says the venv is up to date
# environment:
#   UUV_PYTHON    the python3.11 to build the venv with (default: python3.11 on PATH)
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMP="$VENV/.uuv-sil-setup.sha256"
PIP_VERSION="26.3"

say() { printf 'setup.sh: %s\n' "$*"; }
die() { printf 'setup.sh: error: %s\n' "$*" >&2; exit 1; }

force=0
for arg in "$@"; do
    case "$arg" in
        --force) force=1 ;;
        -h | --help) sed -n '2,12p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) die "unknown argument '$arg' (usage: scripts/setup.sh [--force])" ;;
    esac
done

# --- the interpreter --------------------------------------------------------------------------------
python="${UUV_PYTHON:-}"
if [[ -z "$python" ]]; then
    python="$(command -v python3.11 || true)"
    [[ -n "$python" ]] || die "python3.11 not found on PATH. The ROS 2 Jazzy wheels on PyPI are built for \
CPython 3.11 only: install CPython 3.11 with venv and pip (e.g. Debian/Ubuntu: apt-get install python3.11 \
python3.11-venv; or pyenv install 3.11), or point UUV_PYTHON at one."
fi
py_version="$("$python" -c 'import sys; print("%d.%d.%d" % sys.version_info[:3])' 2>/dev/null)" \
    || die "cannot run '$python'"
[[ "$py_version" == 3.11.* ]] || die "'$python' is Python $py_version; CPython 3.11 is needed (set UUV_PYTHON)"
"$python" -c 'import venv, ensurepip' 2>/dev/null \
    || die "'$python' lacks the venv/ensurepip modules (Debian/Ubuntu: apt-get install python3.11-venv)"

# --- what decides the install: its hash -------------------------------------------------------------
cd "$ROOT"
inputs=(pyproject.toml scripts/setup.sh)
for f in src/*/setup.py src/*/setup.cfg src/*/package.xml; do
    if [[ -e "$f" ]]; then inputs+=("$f"); fi
done
want="$( { printf 'python %s\npip %s\n' "$py_version" "$PIP_VERSION"; sha256sum "${inputs[@]}"; } \
    | sha256sum | cut -d' ' -f1)"

# One setup at a time per checkout (parallel test.sh runs share the venv).
if command -v flock >/dev/null; then
    lock="${TMPDIR:-/tmp}/uuv-sil-setup-$(printf '%s' "$ROOT" | sha256sum | cut -c1-16).lock"
    exec 9>"$lock"
    if ! flock -n 9; then
        say "another setup.sh is running for $ROOT; waiting for it"
        flock 9
    fi
fi

if [[ $force -eq 0 && -x "$VENV/bin/python" && -f "$STAMP" && "$(cat "$STAMP")" == "$want" ]] \
    && "$VENV/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
    say ".venv is up to date (stamp matches; --force to reinstall)"
    exit 0
fi

start=$SECONDS

# --- the venv ---------------------------------------------------------------------------------------
if [[ -x "$VENV/bin/python" ]] \
    && [[ "$("$VENV/bin/python" -c 'import sys; print("%d.%d.%d" % sys.version_info[:3])' 2>/dev/null || true)" \
        == "$py_version" ]]; then
    say "updating .venv ($("$VENV/bin/python" -V 2>&1))"
else
    if [[ -e "$VENV" ]]; then
        say "removing .venv: its interpreter is missing or not Python $py_version"
        rm -rf "$VENV"
    fi
    say "creating .venv with $python (Python $py_version)"
    "$python" -m venv "$VENV"
fi
rm -f "$STAMP"

pip=("$VENV/bin/python" -m pip --no-input --disable-pip-version-check)
install=(install)
if [[ "${CI:-}" == "true" || ! -t 1 ]]; then
    install+=(--progress-bar off)
fi

# setuptools is pinned in pyproject.toml (colcon builds the packages with the venv's setuptools and
# colcon-python-setup-py caps it below 80); the editable builds below reuse it (--no-build-isolation).
setuptools_pin="$("$VENV/bin/python" - <<'EOF'
import re, tomllib
with open("pyproject.toml", "rb") as f:
    project = tomllib.load(f)["project"]
reqs = project["dependencies"] + [r for extra in project["optional-dependencies"].values() for r in extra]
pins = [r for r in reqs if re.match(r"setuptools\s*==", r)]
print(pins[0] if pins else "setuptools<80")
EOF
)"
say "pip install pip==$PIP_VERSION $setuptools_pin"
"${pip[@]}" "${install[@]}" --quiet "pip==$PIP_VERSION" "$setuptools_pin"

packages=()
for d in src/*/; do
    d="${d%/}"
    if [[ -f "$d/setup.py" ]]; then packages+=(-e "$d"); fi
done
[[ ${#packages[@]} -gt 0 ]] || die "no packages (src/*/setup.py) found"

say "pip install -e '.[test]' ${packages[*]}  (one resolver call)"
# setuptools warns, per package, that a flat-layout editable install lets same-named folders in the
# working directory shadow the package; that is this layout by design (src/<pkg>/<pkg>/), so hush it.
PYTHONWARNINGS="ignore:Editable installation" \
    "${pip[@]}" "${install[@]}" --quiet --no-build-isolation -e ".[test]" "${packages[@]}"

"${pip[@]}" check >/dev/null || { "${pip[@]}" check; die "pip check found broken requirements"; }

printf '%s\n' "$want" >"$STAMP"
say "done in $((SECONDS - start)) s: $("$VENV/bin/python" -V 2>&1), $("${pip[@]}" list --format=freeze 2>/dev/null | wc -l) distributions in .venv"
