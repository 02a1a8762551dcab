# syntax=docker/dockerfile:1
# bwthumb container image: bwthumb-server (entrypoint) and the bwthumb CLI (for batch jobs).
# Build from the repository root (deploy/Dockerfile.dockerignore limits the context):
#   docker build -f deploy/Dockerfile -t bwthumb:0.1.0 .
#   docker run --rm -p 127.0.0.1:8080:8080 bwthumb:0.1.0
# tests/deploy/check_deploy.py (CTest: deploy_files) keeps this file in step with
# scripts/install-deps.sh, and runs the runtime root filesystem of the built binaries under chroot.

# ---- build ------------------------------------------------------------------------------------
FROM debian:12 AS build
ARG DEBIAN_FRONTEND=noninteractive
# Exactly BUILD_PACKAGES of scripts/install-deps.sh (the test/benchmark ones are harmless here and
# keep one list to maintain).
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      g++ clang libclang-rt-14-dev cmake ninja-build pkg-config ca-certificates \
      libembree-dev libtinygltf-dev libopencv-dev libpotrace-dev libcpp-httplib-dev nlohmann-json3-dev \
      libdraco-dev libmeshoptimizer-dev libpng-dev zlib1g-dev libssl-dev libhiredis-dev \
      libgtest-dev libgmock-dev libbenchmark-dev \
      libcgal-dev libeigen3-dev libopenvdb-dev lib3mf-dev libtinyobjloader-dev \
      curl python3 python3-yaml \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY CMakeLists.txt LICENSE ./
COPY engine/ engine/
COPY api/ api/
COPY server/ server/
COPY cli/ cli/
COPY deploy/runtime_closure.py deploy/
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DBWTHUMB_BUILD_TESTS=OFF -DBWTHUMB_BUILD_BENCH=OFF \
 && cmake --build /build --target bwthumb-server bwthumb \
 && strip /build/bin/bwthumb-server /build/bin/bwthumb \
 && python3 deploy/runtime_closure.py /rootfs /build/bin/bwthumb-server /build/bin/bwthumb

# ---- runtime ----------------------------------------------------------------------------------
FROM debian:12-slim AS runtime
# No apt here: /rootfs holds the two binaries and exactly the shared libraries `ldd` resolves for
# them (42 from 39 Debian packages, ~150 MB; OpenVDB 57 MB, Embree 44 MB), each with its package's copyright file, and
# usr/share/doc/bwthumb/runtime-libraries.tsv naming package and version (rebuild the image when
# Debian updates one). Installing the same packages with apt would add ~200 MB the processes never
# map: libopencv-core406 depends on libglx0, which depends on Mesa's libglx-mesa0, the DRI drivers
# and LLVM 15 (deploy/runtime_closure.py, docs/deploy.md). The binaries link OpenCV core/imgproc
# only (PNG goes through libpng, not imgcodecs: docs/decisions/encode.md D-encode-7).
COPY --from=build /rootfs/ /
RUN ldconfig \
 && groupadd --system --gid 10001 bwthumb \
 && useradd --system --uid 10001 --gid bwthumb --no-create-home --home-dir /nonexistent \
      --shell /usr/sbin/nologin bwthumb
COPY --from=build /src/LICENSE /usr/share/doc/bwthumb/LICENSE
COPY config/bwthumb.json /etc/bwthumb/bwthumb.json
# The file holds the defaults; the environment overrides single keys (BWTHUMB_<KEY>), flags beat both.
ENV BWTHUMB_CONFIG=/etc/bwthumb/bwthumb.json \
    BWTHUMB_HOST=0.0.0.0
# Numeric, so Kubernetes runAsNonRoot can verify it.
USER 10001:10001
# 8080: the API; 8081: the admin listener (/healthz, /readyz, /metrics on their own threads).
EXPOSE 8080 8081
# SIGTERM drains: /readyz 503 for drain_ms, stop accepting, finish in-flight jobs, exit 0.
STOPSIGNAL SIGTERM
# Liveness without curl: bash (Essential in Debian, always in the image) speaks HTTP/1.0 over
# /dev/tcp to the admin listener and checks the status line. Follows BWTHUMB_ADMIN_PORT.
HEALTHCHECK --interval=15s --timeout=3s --start-period=5s --retries=3 \
  CMD ["bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/${BWTHUMB_ADMIN_PORT:-8081} && printf 'GET /healthz HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && read -r -t 2 status <&3 && [[ $status == 'HTTP/1.'?' 200 '* ]]"]
ENTRYPOINT ["/usr/local/bin/bwthumb-server"]
