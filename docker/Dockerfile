# syntax=docker/dockerfile:1
# LaneRCNN server image: built on Debian 12, run on Debian 12 slim as a
# non-root user. Build from the repository root:
#
#   docker build -f docker/Dockerfile -t lanercnn-server .
#
# The binaries are compiled for the portable x86-64-v3 level (AVX2, FMA),
# never -march=native: a native build on an AVX-512 machine would crash with
# SIGILL elsewhere. Weights are not baked in; mount them at /models (see
# docker/compose.yaml and docker/k8s/).

# ---- build ----------------------------------------------------------------------
FROM debian:12 AS build
ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      build-essential cmake ninja-build pkg-config git ca-certificates \
      libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler \
      libsqlite3-dev libeigen3-dev libboost-dev \
      nlohmann-json3-dev libpugixml-dev libcli11-dev libspdlog-dev libfmt-dev \
      libproj-dev zlib1g-dev libssl-dev libgeographiclib-dev libyaml-cpp-dev \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cmake -S . -B /build -G Ninja \
      -DCMAKE_BUILD_TYPE=Release \
      -DLANERCNN_ISA=x86-64-v3 \
      -DLANERCNN_BUILD_TESTS=OFF \
      -DLANERCNN_BUILD_BENCHMARKS=OFF \
 && ninja -C /build lanercnn-server lanercnn-client lanercnn-map \
 && install -d /out/bin \
 && install -s /build/server/lanercnn-server /build/client/lanercnn-client \
      /build/mapdb/lanercnn-map /out/bin/

# ---- runtime --------------------------------------------------------------------
FROM debian:12-slim AS runtime
ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      libgrpc++1.51 libgrpc29 libprotobuf32 libabsl20220623 libsqlite3-0 libgomp1 \
      libproj25 proj-data libpugixml1v5 libspdlog1.10 libfmt9 zlib1g libssl3 \
      libgeographiclib23 libyaml-cpp0.7 \
      ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --system --gid 10001 lanercnn \
 && useradd --system --uid 10001 --gid lanercnn --home-dir /var/lib/lanercnn \
      --shell /usr/sbin/nologin lanercnn \
 && install -d -o lanercnn -g lanercnn /var/lib/lanercnn /data /models
COPY --from=build /out/bin/ /usr/local/bin/
COPY --chown=lanercnn:lanercnn data/demo_intersection.osm /usr/share/lanercnn/demo_intersection.osm
COPY --chown=lanercnn:lanercnn client/examples/ /usr/share/lanercnn/examples/
USER 10001:10001
WORKDIR /var/lib/lanercnn
# gRPC on 50051, Prometheus /metrics on 9090. Inside a container the server
# must listen on all interfaces; publish the ports deliberately.
EXPOSE 50051 9090
# Readiness through grpc.health.v1: SERVING only once the store is open and
# the model is loaded and warm. The start period covers model loading.
HEALTHCHECK --interval=10s --timeout=3s --start-period=60s --retries=3 \
  CMD ["lanercnn-client", "--server", "127.0.0.1:50051", "--timeout", "2", "health"]
ENTRYPOINT ["lanercnn-server"]
CMD ["--listen", "0.0.0.0:50051", "--metrics-listen", "0.0.0.0:9090", \
     "--store", "/data/maps.db", "--weights", "/models/lanercnn_interaction.safetensors", \
     "--log-format", "json"]
