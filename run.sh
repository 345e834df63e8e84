#!/usr/bin/env bash
# One entry point for a fresh clone:
#   ./run.sh serve [--host H] [--port P]   set up .venv and start the service (embedded default)
#   ./run.sh test [pytest args]            set up .venv, start PostgreSQL/Redis if down, run all checks
#   ./run.sh setup                         only create .venv/ and install everything
#   ./run.sh vendor                        only copy three.js (dashboard) and axe-core (its tests) from npm
set -euo pipefail
cd "$(dirname "$0")"
VENV=.venv
BPY_VERSION=5.0.1

setup() {
    system_packages
    if [ ! -x "$VENV/bin/python" ]; then
        python3 -m venv "$VENV"
    fi
    stamp="$VENV/.installed-$(sha1sum pyproject.toml | cut -c1-12)"
    if [ ! -f "$stamp" ]; then
        "$VENV/bin/python" -m pip install --quiet --upgrade pip
        "$VENV/bin/python" -m pip install --quiet -e ".[test]"
        # Blender as a module for the add-on's test (Python 3.11 wheels only). Its metadata
        # pins numpy<2, which it runs without; --no-deps keeps the project's numpy.
        "$VENV/bin/python" -m pip install --quiet --no-deps "bpy==$BPY_VERSION"
        # compile the generation, bending, encoding and fit kernels into numba's cache now, not
        # during the first textile, yarn or fit someone asks for
        "$VENV/bin/python" -c "import core.textile.warm, core.fit.warm"
        touch "$stamp"
    fi
    vendor_three
    vendor_axe
}

THREE_VERSION=0.170.0
STATIC=api/dashboard_static

vendor_three() {
    # three.js for the dashboard's 3D view, from npm at a pinned version, copied into the
    # static folder (gitignored); OrbitControls imports the module file by its path.
    [ -f "$STATIC/three.module.min.js.$THREE_VERSION" ] && return 0
    if ! command -v npm >/dev/null 2>&1; then
        echo "run.sh: npm is missing; the dashboard's 3D view needs three.js (apt-get install npm)" >&2
        return 0
    fi
    tmp=$(mktemp -d)
    npm install --silent --no-save --no-audit --no-fund --prefix "$tmp" "three@$THREE_VERSION"
    cp "$tmp/node_modules/three/build/three.module.min.js" "$STATIC/three.module.min.js"
    sed "s#from 'three'#from './three.module.min.js'#" \
        "$tmp/node_modules/three/examples/jsm/controls/OrbitControls.js" > "$STATIC/OrbitControls.js"
    rm -rf "$tmp" "$STATIC"/three.module.min.js.*
    touch "$STATIC/three.module.min.js.$THREE_VERSION"
}

AXE_VERSION=4.14.1
AXE_DIR=tests/dashboard/vendor

vendor_axe() {
    # axe-core for the dashboard's browser tests (accessibility rules run in the page), from
    # npm at a pinned version into a gitignored folder of the tests; never served by the dashboard.
    [ -f "$AXE_DIR/axe.min.js.$AXE_VERSION" ] && return 0
    if ! command -v npm >/dev/null 2>&1; then
        echo "run.sh: npm is missing; the dashboard's accessibility tests need axe-core (apt-get install npm)" >&2
        return 0
    fi
    tmp=$(mktemp -d)
    npm install --silent --no-save --no-audit --no-fund --prefix "$tmp" "axe-core@$AXE_VERSION"
    mkdir -p "$AXE_DIR"
    cp "$tmp/node_modules/axe-core/axe.min.js" "$AXE_DIR/axe.min.js"
    rm -rf "$tmp" "$AXE_DIR"/axe.min.js.*
    touch "$AXE_DIR/axe.min.js.$AXE_VERSION"
}

system_packages() {
    # Debian packages, installed when missing (non-fatal): libllvm19 for Mitsuba's llvm_ad_rgb
    # variant (an older libLLVM aborts on the first render; scalar_rgb is the fallback),
    # chromium for the dashboard's browser tests, npm for its three.js and docker-compose to validate
    # docker-compose.yml without an engine (those tests skip, saying why, without them).
    command -v apt-get >/dev/null 2>&1 || return 0
    missing=()
    dpkg -s libllvm19 >/dev/null 2>&1 || missing+=(libllvm19)
    command -v npm >/dev/null 2>&1 || missing+=(npm)
    [ -x /usr/bin/chromium ] || missing+=(chromium)
    command -v docker-compose >/dev/null 2>&1 || docker compose version >/dev/null 2>&1 \
        || missing+=(docker-compose)
    [ ${#missing[@]} -gt 0 ] || return 0
    if [ "$(id -u)" != 0 ]; then
        echo "run.sh: missing Debian packages ${missing[*]} (apt-get install them as root)" >&2
        return 0
    fi
    { apt-get install -y -q "${missing[@]}" >/dev/null \
        || { apt-get update -q >/dev/null && apt-get install -y -q "${missing[@]}" >/dev/null; }; } \
        || echo "run.sh: could not install ${missing[*]}; renders fall back to scalar_rgb, those tests skip" >&2
}

services() {
    # PostgreSQL and Redis for the integration tests; start them when they are down.
    if ! pg_isready -q -h 127.0.0.1 -p 5432 2>/dev/null; then
        pg_ctlcluster --skip-systemctl-redirect "$(ls /etc/postgresql)" main start || true
    fi
    if ! redis-cli -h 127.0.0.1 -p 6379 ping >/dev/null 2>&1; then
        redis-server --daemonize yes --bind 127.0.0.1 -::1 --port 6379 --save "" \
            --appendonly no --dir /var/lib/redis --logfile /var/log/redis/ci.log || true
    fi
    for _ in $(seq 30); do
        pg_isready -q -h 127.0.0.1 -p 5432 && redis-cli -h 127.0.0.1 ping >/dev/null 2>&1 && return 0
        sleep 1
    done
    echo "run.sh: PostgreSQL or Redis did not come up" >&2
    return 1
}

kernel_coverage() {
    # The fit's kernels as plain Python against their references (tests/fit/naive.py), under
    # coverage (settings in pyproject.toml): the figure is printed, below 95 % the run fails.
    NUMBA_DISABLE_JIT=1 "$VENV/bin/python" -m coverage run -m pytest -q -p no:cacheprovider \
        tests/fit/test_kernel_references.py tests/fit/test_speed_kernels.py
    "$VENV/bin/python" -m coverage report
}

cmd="${1:-test}"
shift || true
case "$cmd" in
    setup) setup ;;
    vendor) vendor_three; vendor_axe ;;
    serve) setup; exec "$VENV/bin/yarnfit" serve "$@" ;;
    test)
        setup
        services
        "$VENV/bin/ruff" check .
        kernel_coverage
        exec "$VENV/bin/python" -m pytest -n 2 --durations=20 "$@"
        ;;
    *) echo "usage: ./run.sh setup | vendor | serve [--host H] [--port P] | test [pytest args]" >&2; exit 2 ;;
esac
