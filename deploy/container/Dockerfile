# The three kestrel binaries in a slim image, built from a clean checkout:
#   docker build -f deploy/container/Dockerfile -t kestrel:latest .
# Stage 1 compiles with the toolchain CI uses (rustc 1.95; cargo is all it needs);
# stage 2 is Debian slim with the binaries, CA certificates and a non-root user.
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p kestrel-cli --bins \
 && strip target/release/kestrel target/release/kestrel-coord target/release/kestrel-worker

FROM debian:bookworm-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --uid 65532 --user-group --no-create-home --home-dir /nonexistent kestrel
COPY --from=build /src/target/release/kestrel /usr/local/bin/kestrel
COPY --from=build /src/target/release/kestrel-coord /usr/local/bin/kestrel-coord
COPY --from=build /src/target/release/kestrel-worker /usr/local/bin/kestrel-worker
USER 65532:65532
# The coordinator's gRPC, dashboard and probe ports (deploy/k8s/coordinator.yaml).
EXPOSE 7878 8443 8080
CMD ["kestrel-worker", "--help"]
