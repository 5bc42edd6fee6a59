# Build stage: compile the release binary.
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock rustfmt.toml ./
COPY src ./src
COPY benches ./benches
COPY tests ./tests
COPY openapi ./openapi
COPY static ./static
RUN cargo build --release --locked --bin urdfkin

# Runtime stage: the binary alone, as an unprivileged user.
FROM debian:bookworm-slim
RUN useradd --system --uid 10001 --home-dir /var/lib/urdfkin --create-home urdfkin \
    && mkdir -p /var/lib/urdfkin/data \
    && chown urdfkin /var/lib/urdfkin/data
COPY --from=build /src/target/release/urdfkin /usr/local/bin/urdfkin
USER urdfkin
ENV URDFKIN_ADDR=0.0.0.0:8080 \
    URDFKIN_DATA_DIR=/var/lib/urdfkin/data
VOLUME ["/var/lib/urdfkin/data"]
# Connections are file descriptors: run with `--ulimit nofile=65536:65536` (Docker's default
# soft limit is often 1024, under --max-connections' 900 plus the store's files). SIGTERM
# gives in-flight requests --shutdown-grace-secs (10 s), inside Docker's 10 s stop timeout
# when `docker stop -t 15` is used.
EXPOSE 8080
ENTRYPOINT ["/usr/local/bin/urdfkin"]
