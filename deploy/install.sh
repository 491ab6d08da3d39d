#!/bin/sh
# Install zenswarm on a vehicle's companion computer (or, with --role ground, a ground station).
# Idempotent: a second run leaves the config files that exist (local edits are kept), reuses
# the venv, reinstalls the package and rewrites the units.
#
#   sudo deploy/install.sh --id 3 --fleet alpha --link udpin://0.0.0.0:14540 \
#       --ground tcp/192.168.1.10:7447 --scenario field.toml
#
# Layout (under --prefix, default /):
#   opt/zenswarm/venv/             the venv; bin/swarm
#   etc/zenswarm/agent.toml        agent id, fleet, link URL, router endpoints, keys
#   etc/zenswarm/zenohd-vehicle.json5   the vehicle router, meshed with the ground router
#   etc/zenswarm/keys/             MAVLink signing key, TLS keys (root:zenswarm, 0750)
#   var/cache/zenswarm/numba/      NUMBA_CACHE_DIR (writable by the service)
#   var/lib/zenswarm/              state: the MAVLink signing timestamp
#   etc/systemd/system/zenswarm-agent.service, zenswarm-vehicle-router.service
#
# Options:
#   --prefix DIR          install root (a test root: nothing outside it is touched; no
#                         systemctl is run unless the prefix is /)
#   --no-user             do not create the zenswarm system user (print the useradd command
#                         that would run); files are then left owned by the caller
#   --python PY           the interpreter for the venv (default python3)
#   --reuse-site-packages the venv sees PY's site-packages (a .pth file) and the project is
#                         installed with pip --no-index --no-deps --no-build-isolation: no
#                         download at all; PY must hold the dependencies and setuptools>=77
#   --wheels DIR          offline install from a wheelhouse (pip --no-index --find-links DIR)
#   --source DIR          the zenswarm checkout (default: this script's parent directory)
#   --id N --fleet F --link URL --ground ENDPOINT --scenario FILE   written into new configs
#   --signing-key FILE    the MAVLink 2 signing key (32 bytes, the flight controller's; see
#                         deploy/README.md): copied to etc/zenswarm/keys/mavlink-signing.key
#                         (0640 root:zenswarm), checked, and named in a new agent.toml
#   --router zenohd|embedded   the vehicle router's binary (default zenohd if on PATH)
#   --warm-cache          compile the numba planners into the cache now (`swarm warm`;
#                         the first start is warm)
#   --role vehicle|ground
set -eu

PREFIX=/ NO_USER=0 PYTHON=python3 REUSE=0 WHEELS= WARM=0 ROLE=vehicle ROUTER=
SOURCE=$(cd "$(dirname "$0")/.." && pwd)
VEHICLE_ID=1 FLEET=default LINK= GROUND=tcp/192.0.2.10:7447 SCENARIO= SIGNING_KEY=
while [ $# -gt 0 ]; do
    case $1 in
        --prefix) PREFIX=$2; shift ;;
        --no-user) NO_USER=1 ;;
        --python) PYTHON=$2; shift ;;
        --reuse-site-packages) REUSE=1 ;;
        --wheels) WHEELS=$2; shift ;;
        --source) SOURCE=$2; shift ;;
        --id) VEHICLE_ID=$2; shift ;;
        --fleet) FLEET=$2; shift ;;
        --link) LINK=$2; shift ;;
        --ground) GROUND=$2; shift ;;
        --scenario) SCENARIO=$2; shift ;;
        --signing-key) SIGNING_KEY=$2; shift ;;
        --router) ROUTER=$2; shift ;;
        --warm-cache) WARM=1 ;;
        --role) ROLE=$2; shift ;;
        -h|--help) sed -n '2,/^set -eu/p' "$0" | sed 's/^# \{0,1\}//;/^set -eu/d'; exit 0 ;;
        *) echo "install.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done
case $ROLE in vehicle|ground) ;; *) echo "install.sh: --role vehicle or ground" >&2; exit 2 ;; esac
if [ -n "$SIGNING_KEY" ]; then  # before anything is touched; the agent's own rules (stdlib only)
    PYTHONPATH=$SOURCE "$PYTHON" -m agent.links.mavlink_signing check "$SIGNING_KEY" >/dev/null \
        || { echo "install.sh: --signing-key $SIGNING_KEY refused (above)" >&2; exit 1; }
fi

if [ "$PREFIX" != / ]; then  # absolute: the paths are written into units and configs
    mkdir -p "$PREFIX" && PREFIX=$(cd "$PREFIX" && pwd)
fi
PREFIX=${PREFIX%/}
OPT=$PREFIX/opt/zenswarm VENV=$PREFIX/opt/zenswarm/venv ETC=$PREFIX/etc/zenswarm
CACHE=$PREFIX/var/cache/zenswarm STATE=$PREFIX/var/lib/zenswarm UNITS=$PREFIX/etc/systemd/system
USERADD="useradd --system --user-group --home-dir /var/lib/zenswarm --no-create-home --shell /usr/sbin/nologin zenswarm"
say() { echo "install.sh: $*"; }

# -- the system user ---------------------------------------------------------------------------
HAVE_USER=0
if getent passwd zenswarm >/dev/null 2>&1; then
    HAVE_USER=1
    say "user: zenswarm exists"
elif [ "$NO_USER" = 1 ]; then
    say "user: skipped (--no-user); would run: $USERADD"
elif [ "$(id -u)" != 0 ]; then
    echo "install.sh: creating the zenswarm user needs root (or pass --no-user)" >&2; exit 1
else
    say "user: $USERADD"
    $USERADD
    HAVE_USER=1
fi
owner() {  # owner USER:GROUP PATH...: only when the user exists and we are root
    spec=$1; shift
    if [ "$HAVE_USER" = 1 ] && [ "$(id -u)" = 0 ]; then chown -R "$spec" "$@"; fi
}

# -- the venv and the package ------------------------------------------------------------------
mkdir -p "$OPT" "$ETC/keys" "$CACHE/numba" "$STATE" "$UNITS"
if [ ! -x "$VENV/bin/python" ]; then
    if [ "$REUSE" = 1 ]; then
        "$PYTHON" -m venv --without-pip "$VENV"  # pip and setuptools come from PY's site
    else
        "$PYTHON" -m venv "$VENV"
    fi
    say "venv: created $VENV"
else
    say "venv: $VENV exists"
fi
if [ "$REUSE" = 1 ]; then
    SITE=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
    "$PYTHON" -c 'import site; print("\n".join(site.getsitepackages()))' > "$SITE/zenswarm-reuse.pth"
fi
# pip builds in the tree it is given: build a copy, never the checkout
STAGE=$(mktemp -d)
trap 'rm -rf "$STAGE"' EXIT
(cd "$SOURCE" && tar --exclude=__pycache__ --exclude='*.egg-info' --exclude=build \
    -cf - pyproject.toml README.md messages agent central sim) | tar -C "$STAGE" -xf -
if [ "$REUSE" = 1 ]; then
    PIP_ARGS="--no-index --no-deps --no-build-isolation"
elif [ -n "$WHEELS" ]; then
    PIP_ARGS="--no-index --find-links $WHEELS"
else
    PIP_ARGS=
fi
# shellcheck disable=SC2086 # PIP_ARGS is a list of flags
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check $PIP_ARGS "$STAGE"
say "package: zenswarm installed in $VENV ($([ "$REUSE" = 1 ] && echo 'no index, no deps' || echo "${PIP_ARGS:-from the index}"))"

# -- configuration (written once: local edits survive a re-run) ---------------------------------
write_once() {  # write_once PATH: stdin -> PATH unless it exists
    if [ -e "$1" ]; then say "config: $1 kept"; cat >/dev/null; else cat >"$1"; say "config: $1 written"; fi
}
if [ -z "$ROUTER" ]; then
    if command -v zenohd >/dev/null 2>&1; then ROUTER=zenohd; else ROUTER=embedded; fi
fi
if [ "$ROLE" = vehicle ]; then
    ROUTER_CONFIG=$ETC/zenohd-vehicle.json5
    sed "s|tcp/192.0.2.10:7447|$GROUND|" "$SOURCE/deploy/zenohd-vehicle.json5" | write_once "$ROUTER_CONFIG"
    if [ -n "$SCENARIO" ]; then install -m 644 "$SCENARIO" "$ETC/scenario.toml"; fi
    KEY_PATH=
    if [ -n "$SIGNING_KEY" ]; then
        KEY_PATH=$ETC/keys/mavlink-signing.key
        install -m 640 "$SIGNING_KEY" "$KEY_PATH"
        owner root:zenswarm "$KEY_PATH"
        say "key: $KEY_PATH (0640)"
        if [ -e "$ETC/agent.toml" ] && ! grep -q "^signing_key = \"$KEY_PATH\"" "$ETC/agent.toml"; then
            say "note: $ETC/agent.toml is kept: set [link] signing_key = \"$KEY_PATH\" in it"
        fi
    fi
    write_once "$ETC/agent.toml" <<EOF
# zenswarm agent site configuration (swarm agent --config $ETC/agent.toml); see deploy/README.md
[agent]
id = $VEHICLE_ID
fleet = "$FLEET"
# the map, vehicles and parameters; "" = ask the simulator (sim:// links only)
scenario = "$([ -n "$SCENARIO" ] && echo "$ETC/scenario.toml")"
numba_cache_dir = "$CACHE/numba"

[link]
# sim:// (the simulator over Zenoh), udpin://0.0.0.0:14540, serial:///dev/ttyACM0:57600
url = "$LINK"
heartbeat_timeout_s = 3.0
# MAVLink 2 signing: a 32-byte key shared with the flight controller ("" = unsigned)
signing_key = "$KEY_PATH"
signing_timestamp = "$STATE/mavlink-signing.timestamp"
signing_link_id = 0

[zenoh]
# the vehicle's own router (zenswarm-vehicle-router.service), meshed with the ground router
connect = ["tcp/127.0.0.1:7447"]
# a Zenoh client JSON5 file with TLS certificates and keys under $ETC/keys ("" = none)
config = ""
connect_timeout_s = 30.0
EOF
else
    ROUTER_CONFIG=$ETC/zenohd.json5
    write_once "$ROUTER_CONFIG" < "$SOURCE/deploy/zenohd.json5"
fi
chmod 750 "$ETC/keys"
owner root:zenswarm "$ETC/keys"
owner zenswarm:zenswarm "$CACHE" "$STATE"

# -- systemd units -----------------------------------------------------------------------------
if [ "$ROUTER" = zenohd ]; then
    ROUTER_EXEC="$(command -v zenohd || echo /usr/bin/zenohd) -c $ROUTER_CONFIG"
else  # the embedded router: a Python Zenoh session in router mode, same config file
    LISTEN=$([ "$ROLE" = vehicle ] && echo tcp/127.0.0.1:7447 || echo tcp/0.0.0.0:7447)
    ROUTER_EXEC="$VENV/bin/swarm router --config $ROUTER_CONFIG --listen $LISTEN"
fi
unit() {  # unit NAME: deploy/systemd/NAME.in -> UNITS/NAME, placeholders filled
    sed -e "s|@VENV@|$VENV|g" -e "s|@ETC@|$ETC|g" -e "s|@CACHE@|$CACHE|g" \
        -e "s|@STATE@|$STATE|g" -e "s|@ROUTER_EXEC@|$ROUTER_EXEC|g" \
        "$SOURCE/deploy/systemd/$1.in" > "$UNITS/$1"
    say "unit: $UNITS/$1"
}
if [ "$ROLE" = vehicle ]; then
    UNIT_NAMES="zenswarm-vehicle-router.service zenswarm-agent.service"
else
    UNIT_NAMES="zenswarm-router.service"
fi
for name in $UNIT_NAMES; do unit "$name"; done

# -- numba cache -------------------------------------------------------------------------------
if [ "$WARM" = 1 ] && [ "$ROLE" = vehicle ]; then
    # from /, without PYTHONPATH: the installed package's kernels, not a checkout's
    # a vehicle's kernels: both planners (its kind comes with the scenario), in parallel
    (cd / && env -u PYTHONPATH NUMBA_CACHE_DIR="$CACHE/numba" \
        "$VENV/bin/python" -m sim.warm --only ground flight)
    owner zenswarm:zenswarm "$CACHE"
    say "cache: planners compiled into $CACHE/numba"
fi

if [ "$PREFIX" = "" ] && [ -d /run/systemd/system ]; then
    systemctl daemon-reload
    say "next: systemctl enable --now $UNIT_NAMES"
else
    say "done under ${PREFIX:-/} (systemd not running here, or a test prefix: no systemctl run)"
fi
