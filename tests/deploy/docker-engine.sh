#!/usr/bin/env bash
# A Docker engine on a machine like the development and CI ones (see DOCKER.md):
# Debian's docker.io, a daemon that touches no network setting (--iptables=false
# --bridge=none, vfs storage), and a local base image built with debootstrap, since
# no image registry is reachable.
#
#   tests/deploy/docker-engine.sh install   install docker.io, docker-compose, debootstrap if missing
#   tests/deploy/docker-engine.sh start     install if missing, start dockerd unless one answers;
#                                           prints the PID of the daemon it started (nothing if
#                                           one was already running)
#   tests/deploy/docker-engine.sh base [IMAGE]   build the local base image (Debian bookworm +
#                                           python3 + the machine's CA bundle) unless it exists
#   tests/deploy/docker-engine.sh stop PID  stop the daemon started by `start`
#
# Exit codes: 0 done, 3 no engine can start here (reason on stderr), other: failure.
set -euo pipefail

BASE_IMAGE_DEFAULT=local/python-base:bookworm
MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org/debian}

say() { echo "docker-engine: $*" >&2; }
cannot() { say "no engine can start here: $*"; exit 3; }

engine_answers() { docker info >/dev/null 2>&1; }

install_missing() {
  local missing=()
  command -v dockerd >/dev/null 2>&1 || missing+=(docker.io)
  command -v docker-compose >/dev/null 2>&1 || missing+=(docker-compose)
  command -v debootstrap >/dev/null 2>&1 || missing+=(debootstrap)
  [ ${#missing[@]} -eq 0 ] && return 0
  [ "$(id -u)" -eq 0 ] || cannot "${missing[*]} missing and not root to install them"
  command -v apt-get >/dev/null 2>&1 || cannot "${missing[*]} missing and no apt-get"
  say "installing ${missing[*]}"
  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"; } >&2 \
    || cannot "apt-get install ${missing[*]} failed"
}

start() {
  install_missing
  if engine_answers; then
    say "an engine already answers; using it"
    return 0
  fi
  [ "$(id -u)" -eq 0 ] || cannot "no engine answers and starting dockerd needs root"
  local log
  log=${DOCKERD_LOG:-/tmp/trustlab-dockerd.log}
  # setsid + all three streams redirected: the daemon outlives this script and holds
  # no pipe of whoever called it.
  setsid dockerd --storage-driver=vfs --iptables=false --bridge=none \
    </dev/null >"$log" 2>&1 &
  local pid=$!
  for _ in $(seq 1 60); do
    if engine_answers; then
      say "dockerd $pid started (log $log)"
      echo "$pid"
      return 0
    fi
    if ! kill -0 "$pid" 2>/dev/null; then
      cannot "dockerd exited at start: $(tail -n 5 "$log" | tr '\n' ' ')"
    fi
    sleep 1
  done
  kill "$pid" 2>/dev/null || true
  cannot "dockerd did not answer within 60 s: $(tail -n 5 "$log" | tr '\n' ' ')"
}

base() {
  local image=${1:-$BASE_IMAGE_DEFAULT}
  if docker image inspect "$image" >/dev/null 2>&1; then
    say "base image $image exists"
    return 0
  fi
  command -v debootstrap >/dev/null 2>&1 || install_missing
  local rootfs
  rootfs=$(mktemp -d /tmp/rootfs.XXXXXX)
  trap 'rm -rf "$rootfs"' RETURN
  say "building $image with debootstrap from $MIRROR"
  debootstrap --variant=minbase --include=python3,python3-venv,python3-pip,ca-certificates \
    bookworm "$rootfs" "$MIRROR" >&2
  # pip inside the build reaches the registries through this machine's TLS setup
  cp /etc/ssl/certs/ca-certificates.crt "$rootfs/etc/ssl/certs/ca-certificates.crt"
  printf '[global]\ncert = /etc/ssl/certs/ca-certificates.crt\n' >"$rootfs/etc/pip.conf"
  rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/*
  chmod 755 "$rootfs"  # mktemp made it 0700: the image's / would shut out non-root users
  # an imported image has no configuration: give it the PATH every base image has
  tar -C "$rootfs" -c . | docker import \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' - "$image" >&2
  say "base image $image built"
}

stop() {
  local pid=${1:?usage: $0 stop PID}
  kill -0 "$pid" 2>/dev/null || { say "dockerd $pid is not running"; return 0; }
  [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = dockerd ] || { say "process $pid is not dockerd"; exit 1; }
  kill -TERM "$pid"
  for _ in $(seq 1 30); do
    kill -0 "$pid" 2>/dev/null || { say "dockerd $pid stopped"; return 0; }
    sleep 1
  done
  say "dockerd $pid still running after 30 s: SIGKILL"
  kill -KILL "$pid" 2>/dev/null || true
}

case "${1:-}" in
  install) install_missing ;;
  start) start ;;
  base) base "${2:-}" ;;
  stop) stop "${2:-}" ;;
  *) echo "usage: $0 install | start | base [IMAGE] | stop PID" >&2; exit 2 ;;
esac
