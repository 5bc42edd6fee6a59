# Three urdfkin replicas on one PostgreSQL behind haproxy, with Docker Compose: the layout of
# deploy/local.sh in containers. From the repository's top directory:
#
#   printf '%s' "$(head -c 24 /dev/urandom | base64)" > deploy/admin-token
#   URDFKIN_DB_PASSWORD=$(head -c 18 /dev/urandom | base64) docker compose -f deploy/compose.yaml up --build
#
# then use http://localhost:8080 as the one server. Robots live in the `pgdata` volume.
name: urdfkin

x-replica: &replica
  build:
    context: ..
    dockerfile: Dockerfile
  image: urdfkin:latest
  environment:
    URDFKIN_DATABASE_URL: postgres://urdfkin:${URDFKIN_DB_PASSWORD:?set URDFKIN_DB_PASSWORD}@postgres:5432/urdfkin
    # haproxy appends the client's address to X-Forwarded-For; the replicas read that one.
    URDFKIN_TRUST_PROXY: "true"
    URDFKIN_LOG_FORMAT: json
    URDFKIN_ADMIN_TOKEN_FILE: /run/secrets/admin_token
  secrets: [admin_token]
  ulimits:
    nofile: { soft: 65536, hard: 65536 }
  # SIGTERM, then --shutdown-grace-secs (10 s) for in-flight requests, inside this.
  stop_grace_period: 15s
  restart: unless-stopped
  depends_on:
    postgres: { condition: service_healthy }

services:
  postgres:
    image: postgres:15-bookworm
    environment:
      POSTGRES_USER: urdfkin
      POSTGRES_PASSWORD: ${URDFKIN_DB_PASSWORD:?set URDFKIN_DB_PASSWORD}
      POSTGRES_DB: urdfkin
    volumes: [pgdata:/var/lib/postgresql/data]
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "urdfkin", "-d", "urdfkin"]
      interval: 2s
      retries: 30
    restart: unless-stopped

  replica1: *replica
  replica2: *replica
  replica3: *replica

  haproxy:
    image: haproxy:2.6
    volumes: [./haproxy.cfg:/usr/local/etc/haproxy/haproxy.cfg:ro]
    environment:
      URDFKIN_LB_ADDR: ":8080"
      URDFKIN_REPLICA_1: replica1:8080
      URDFKIN_REPLICA_2: replica2:8080
      URDFKIN_REPLICA_3: replica3:8080
      # Docker's DNS: a restarted replica container may come back with a new address.
      URDFKIN_RESOLVER: 127.0.0.11:53
    ports: ["8080:8080"]
    depends_on: [replica1, replica2, replica3]
    restart: unless-stopped

secrets:
  admin_token:
    file: ./admin-token

volumes:
  pgdata:
