#!/usr/bin/env bash
# Start a throw-away PostgreSQL server on loopback for the database tests and print the
# URL to use.  Installs Debian's postgresql package when it is missing.  Usage:
#   url=$(bash .ci/postgres.sh DIR)      # DIR: where the cluster lives (deleted by caller)
set -euo pipefail
dir=$1
# a free loopback port, unless one is given
port=${GRIPDB_PG_PORT:-$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')}
bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1 || true)
if [ -z "$bin" ] || [ ! -x "$bin/initdb" ]; then
  apt-get update -qq >&2
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >&2
  bin=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -n 1)
fi
id postgres >/dev/null 2>&1 || useradd --system --home-dir "$dir" postgres
mkdir -p "$dir"
chown postgres "$dir"
chmod 755 "$dir"
run() { if [ "$(id -u)" = 0 ]; then su postgres -s /bin/sh -c "$*"; else sh -c "$*"; fi; }
run "'$bin/initdb' -D '$dir/data' -U postgres -A trust --no-sync" >&2
run "'$bin/pg_ctl' -D '$dir/data' -l '$dir/log' -w -o \"-h 127.0.0.1 -p $port -k '$dir' -c fsync=off\" start" >&2
run "'$bin/createdb' -h 127.0.0.1 -p $port -U postgres gripdb_test" >&2
echo "postgresql+psycopg://postgres@127.0.0.1:$port/gripdb_test"
