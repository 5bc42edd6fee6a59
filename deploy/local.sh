#!/usr/bin/env bash
# Three urdfkin replicas on one PostgreSQL, behind haproxy, all on loopback: the shared
# server of deploy/README.md, runnable on one machine. Needs Debian's `postgresql` and
# `haproxy` packages (apt-get install postgresql haproxy).
#
#   deploy/local.sh up DIR            start PostgreSQL, 3 replicas and haproxy; state in DIR
#   deploy/local.sh down DIR          stop them all
#   deploy/local.sh kill-replica DIR N    SIGKILL replica N (1-3)
#   deploy/local.sh start-replica DIR N   start replica N again
#   deploy/local.sh restart-db DIR    restart PostgreSQL (fast shutdown)
#   deploy/local.sh db-up DIR         PostgreSQL alone; prints its URL
#   deploy/local.sh env DIR           the addresses, as shell variables
#
# Settings (environment, read by `up` and `db-up`, then kept in DIR/env):
#   URDFKIN_BIN            the server binary (default: target/release/urdfkin, built if missing)
#   URDFKIN_LB_PORT        haproxy's port (8180); the replicas take the next three
#   URDFKIN_PG_PORT        PostgreSQL's port (8190)
#   URDFKIN_REPLICA_ARGS   more flags for every replica
# The database is a throwaway cluster in DIR/pg, listening on 127.0.0.1 only; the servers
# log in as `urdfkin`, a role that owns its database and nothing else, with a random
# password (DIR/pg/password, readable by its owner only).
#
# This is one machine's demonstration: its users can reach the replicas' loopback ports
# directly, past haproxy and its limits. In production, put the replicas where only the
# balancer reaches them (a private network, or a firewall), since they trust the
# X-Forwarded-For it sends (--trust-proxy).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
cmd=${1:-}
dir=${2:-}
[ -n "$cmd" ] && [ -n "$dir" ] || { sed -n '2,20p' "$0" >&2; exit 2; }
# Nothing runs from a directory that is gone: nothing to stop.
[ "$cmd" = down ] && [ ! -d "$dir" ] && exit 0
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)

pg_bin() {
  if command -v pg_config >/dev/null && [ -x "$(pg_config --bindir)/initdb" ]; then
    pg_config --bindir
  else
    ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1
  fi
}

# PostgreSQL refuses to run as root: then its commands run as the `postgres` user.
as_pg() {
  if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}

# Waits until http://127.0.0.1:PORT/healthz answers 200 (up to 20 s).
wait_healthy() {
  local port=$1
  for _ in $(seq 1 200); do
    if (exec 3<>"/dev/tcp/127.0.0.1/$port" && printf 'GET /healthz HTTP/1.0\r\n\r\n' >&3 && head -1 <&3 | grep -q ' 200') 2>/dev/null; then
      return 0
    fi
    sleep 0.1
  done
  echo "nothing healthy on port $port after 20 s" >&2
  return 1
}

save_env() {
  local lb=${URDFKIN_LB_PORT:-8180}
  local bin=${URDFKIN_BIN:-$here/../target/release/urdfkin}
  if [ ! -x "$bin" ]; then
    (cd "$here/.." && cargo build --release --quiet)
  fi
  cat > "$dir/env" <<ENV
URDFKIN_BIN='$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin")'
LB_PORT=$lb
REPLICA_PORTS='$((lb + 1)) $((lb + 2)) $((lb + 3))'
PG_PORT=${URDFKIN_PG_PORT:-8190}
REPLICA_ARGS='${URDFKIN_REPLICA_ARGS:-}'
ENV
}

load_env() {
  [ -f "$dir/env" ] || save_env
  # shellcheck disable=SC1091
  . "$dir/env"
  local password
  password=$(cat "$dir/pg/password" 2>/dev/null || true)
  DATABASE_URL="postgres://urdfkin:$password@127.0.0.1:$PG_PORT/urdfkin"
}

db_up() {
  load_env
  local bin pg=$dir/pg
  bin=$(pg_bin)
  [ -n "$bin" ] || { echo "PostgreSQL is not installed (apt-get install postgresql)" >&2; exit 1; }
  local fresh=""
  if [ ! -f "$pg/data/PG_VERSION" ]; then
    fresh=1
    mkdir -p "$pg"
    chmod 700 "$pg"
    # The cluster's owner must reach its directory (others may only pass through DIR).
    if [ "$(id -u)" = 0 ]; then chmod o+x "$dir"; chown postgres: "$pg"; fi
    # The superuser `postgres` logs in only through the socket, as the `postgres` system
    # user; TCP clients need a password.
    as_pg "$bin/initdb" -D "$pg/data" -U postgres --auth-local=peer --auth-host=scram-sha-256 >"$pg/initdb.log"
  fi
  as_pg "$bin/pg_ctl" -D "$pg/data" -l "$pg/log" -w -t 30 \
    -o "-p $PG_PORT -k $pg -c listen_addresses=127.0.0.1" start >/dev/null
  if [ -n "$fresh" ]; then
    # The servers' role owns its database and nothing else: no superuser rights.
    local password
    password=$(head -c 18 /dev/urandom | base64 | tr -d '/+=')
    as_pg "$bin/psql" -h "$pg" -p "$PG_PORT" -U postgres -d postgres -qv ON_ERROR_STOP=1 \
      -c "CREATE ROLE urdfkin LOGIN NOSUPERUSER NOCREATEDB NOCREATEROLE PASSWORD '$password'" \
      -c "CREATE DATABASE urdfkin OWNER urdfkin" >/dev/null
    (umask 077 && printf '%s\n' "$password" >"$pg/password")
  fi
  load_env
  echo "$DATABASE_URL"
}

start_replica() {
  load_env
  local n=$1 port
  port=$(echo "$REPLICA_PORTS" | cut -d' ' -f"$n")
  # shellcheck disable=SC2086
  URDFKIN_DATABASE_URL=$DATABASE_URL setsid "$URDFKIN_BIN" --addr "127.0.0.1:$port" --trust-proxy \
    --log-format json $REPLICA_ARGS >>"$dir/replica-$n.log" 2>&1 </dev/null &
  echo $! >"$dir/replica-$n.pid"
  wait_healthy "$port"
}

stop_pid() {
  local file=$1 signal=${2:-TERM}
  if [ -f "$file" ]; then
    kill "-$signal" "$(cat "$file")" 2>/dev/null || true
    rm -f "$file"
  fi
}

case "$cmd" in
  up)
    save_env
    db_up >/dev/null
    for n in 1 2 3; do start_replica "$n"; done
    load_env
    set -- $REPLICA_PORTS
    URDFKIN_LB_ADDR="127.0.0.1:$LB_PORT" URDFKIN_REPLICA_1="127.0.0.1:$1" URDFKIN_REPLICA_2="127.0.0.1:$2" \
      URDFKIN_REPLICA_3="127.0.0.1:$3" haproxy -f "$here/haproxy.cfg" -D -p "$dir/haproxy.pid"
    wait_healthy "$LB_PORT"
    echo "haproxy on http://127.0.0.1:$LB_PORT; replicas on ports $REPLICA_PORTS; logs in $dir"
    ;;
  db-up)
    save_env
    db_up
    ;;
  down)
    # Only the pid files and the cluster's directory: no settings, so never a build.
    stop_pid "$dir/haproxy.pid"
    for n in 1 2 3; do stop_pid "$dir/replica-$n.pid"; done
    if [ -f "$dir/pg/data/postmaster.pid" ]; then
      as_pg "$(pg_bin)/pg_ctl" -D "$dir/pg/data" -m fast -w stop >/dev/null || true
    fi
    ;;
  kill-replica)
    stop_pid "$dir/replica-$3.pid" KILL
    ;;
  start-replica)
    start_replica "$3"
    ;;
  restart-db)
    load_env
    as_pg "$(pg_bin)/pg_ctl" -D "$dir/pg/data" -l "$dir/pg/log" -m fast -w -t 30 restart >/dev/null
    ;;
  env)
    load_env
    echo "LB=http://127.0.0.1:$LB_PORT"
    n=1
    for port in $REPLICA_PORTS; do echo "REPLICA_$n=http://127.0.0.1:$port"; n=$((n + 1)); done
    echo "URDFKIN_DATABASE_URL=$DATABASE_URL"
    ;;
  *)
    sed -n '2,20p' "$0" >&2
    exit 2
    ;;
esac
