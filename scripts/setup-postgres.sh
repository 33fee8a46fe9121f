#!/usr/bin/env bash
# Install PostgreSQL from the system's packages if missing, start a server on loopback if none is
# running, and create the role and database the scale-out test uses. Idempotent.
#   DLSM_PG_PORT (default 5432). Prints the URL to use as DLSM_PG_URL.
set -euo pipefail
PORT="${DLSM_PG_PORT:-5432}"

if [ "$(id -u)" = 0 ]; then
  SUDO=""
  as_postgres() { runuser -u postgres -- "$@"; }
else
  SUDO="sudo"
  as_postgres() { sudo -u postgres -- "$@"; }
fi

if ! ls /usr/lib/postgresql/*/bin/postgres >/dev/null 2>&1; then
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y postgresql
fi

if ! pg_isready -h 127.0.0.1 -p "$PORT" -q; then
  VER="$(ls /usr/lib/postgresql | sort -n | tail -1)"
  if ! pg_lsclusters -h 2>/dev/null | awk '{print $1" "$2}' | grep -q "^$VER main$"; then
    $SUDO pg_createcluster "$VER" main -p "$PORT" -- --auth-host=scram-sha-256
  fi
  # pg_ctlcluster works without systemd (containers, CI).
  $SUDO pg_ctlcluster "$VER" main start || true
  for _ in $(seq 1 30); do
    pg_isready -h 127.0.0.1 -p "$PORT" -q && break
    sleep 1
  done
  pg_isready -h 127.0.0.1 -p "$PORT"
fi

psql_admin() { as_postgres psql -p "$PORT" -v ON_ERROR_STOP=1 -tAc "$1"; }
if [ "$(psql_admin "SELECT 1 FROM pg_roles WHERE rolname = 'dlsm'")" != 1 ]; then
  # CREATEDB: the test makes a fresh database per run.
  psql_admin "CREATE ROLE dlsm LOGIN CREATEDB PASSWORD 'dlsm'"
fi
if [ "$(psql_admin "SELECT 1 FROM pg_database WHERE datname = 'dlsm'")" != 1 ]; then
  psql_admin "CREATE DATABASE dlsm OWNER dlsm"
fi
echo "DLSM_PG_URL=postgres://dlsm:dlsm@127.0.0.1:$PORT/dlsm"
