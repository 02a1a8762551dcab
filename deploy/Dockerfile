# syntax=docker/dockerfile:1
# bwthumb container image: bwthumb-server (entrypoint) and the bwthumb CLI (for batch jobs).
# Build from the repository root (deploy/Dockerfile.dockerignore limits the context):
#   docker build -f deploy/Dockerfile -t bwthumb:0.1.0 .
#   docker run --rm -p 127.0.0.1:8080:8080 bwthumb:0.1.0
# tests/deploy/check_deploy.py (CTest: deploy_files) keeps this file in step with
# scripts/install-deps.sh and with `ldd` of the built binaries.

# ---- build ------------------------------------------------------------------------------------
FROM debian:12 AS build
ARG DEBIAN_FRONTEND=noninteractive
# Exactly BUILD_PACKAGES of scripts/install-deps.sh (the test/benchmark ones are harmless here and
# keep one list to maintain).
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      g++ clang libclang-rt-14-dev cmake ninja-build pkg-config ca-certificates \
      libembree-dev libtinygltf-dev libopencv-dev libpotrace-dev libcpp-httplib-dev nlohmann-json3-dev \
      libdraco-dev libmeshoptimizer-dev libpng-dev zlib1g-dev libssl-dev \
      libgtest-dev libgmock-dev libbenchmark-dev \
      curl python3 python3-yaml \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY CMakeLists.txt LICENSE ./
COPY engine/ engine/
COPY api/ api/
COPY server/ server/
COPY cli/ cli/
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DBWTHUMB_BUILD_TESTS=OFF -DBWTHUMB_BUILD_BENCH=OFF \
 && cmake --build /build --target bwthumb-server bwthumb \
 && strip /build/bin/bwthumb-server /build/bin/bwthumb

# ---- runtime ----------------------------------------------------------------------------------
FROM debian:12 AS runtime
ARG DEBIAN_FRONTEND=noninteractive
# The shared libraries the binaries load, as Debian packages: ldd build/bin/bwthumb-server ->
# dpkg -S -> package (libc6, libgcc-s1, libstdc++6 are in every base image). Regenerate with
#   python3 tests/deploy/check_deploy.py --server build/bin/bwthumb-server --print-runtime-packages
# First the libraries the binaries link directly, then what those pull in (mostly OpenCV
# imgcodecs -> GDAL and image formats). Listed explicitly so the image holds nothing else.
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      libembree3-3 libtbb12 libtinygltf2d libdraco7 libmeshoptimizer2d libopencv-core406 \
      libopencv-imgproc406 libopencv-imgcodecs406 libpotrace0 libcpp-httplib0.11 libssl3 \
      libaec0 libaom3 libarmadillo11 libarpack2 libblas3 libblosc1 libbrotli1 libbsd0 libbz2-1.0 \
      libcfitsio10 libcharls2 libcom-err2 libcurl3-gnutls libcurl4 libdav1d6 libde265-0 \
      libdeflate0 libexpat1 libffi8 libfontconfig1 libfreetype6 libfreexl1 libfyba0 libgdal32 \
      libgdcm3.0 libgeos-c1v5 libgeos3.11.1 libgeotiff5 libgfortran5 libgif7 libglvnd0 libglx0 \
      libgmp10 libgnutls30 libgssapi-krb5-2 libhdf4-0-alt libhdf5-103-1 libhdf5-hl-100 libheif1 \
      libhogweed6 libicu72 libidn2-0 libimath-3-1-29 libjbig0 libjpeg62-turbo libjson-c5 \
      libk5crypto3 libkeyutils1 libkmlbase1 libkmldom1 libkmlengine1 libkrb5-3 libkrb5support0 \
      liblapack3 liblcms2-2 libldap-2.5-0 liblerc4 libltdl7 liblz4-1 liblzma5 libmariadb3 libmd0 \
      libminizip1 libnetcdf19 libnettle8 libnghttp2-14 libnspr4 libnss3 libnuma1 libodbc2 \
      libodbcinst2 libogdi4.1 libopenexr-3-1-30 libopenjp2-7 libp11-kit0 libpcre2-8-0 libpng16-16 \
      libpoppler126 libpq5 libproj25 libpsl5 libqhull-r8.0 libquadmath0 librtmp1 librttopo1 \
      libsasl2-2 libsnappy1v5 libspatialite7 libsqlite3-0 libssh2-1 libstb0 libsuperlu5 libsz2 \
      libtasn1-6 libtiff6 libtirpc3 libunistring2 liburiparser1 libuuid1 libwebp7 libx11-6 \
      libx265-199 libxau6 libxcb1 libxdmcp6 libxerces-c3.2 libxml2 libzstd1 zlib1g \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --system --gid 10001 bwthumb \
 && useradd --system --uid 10001 --gid bwthumb --no-create-home --home-dir /nonexistent \
      --shell /usr/sbin/nologin bwthumb
COPY --from=build /build/bin/bwthumb-server /build/bin/bwthumb /usr/local/bin/
COPY --from=build /src/LICENSE /usr/share/doc/bwthumb/LICENSE
COPY config/bwthumb.json /etc/bwthumb/bwthumb.json
# The file holds the defaults; the environment overrides single keys (BWTHUMB_<KEY>), flags beat both.
ENV BWTHUMB_CONFIG=/etc/bwthumb/bwthumb.json \
    BWTHUMB_HOST=0.0.0.0
# Numeric, so Kubernetes runAsNonRoot can verify it.
USER 10001:10001
EXPOSE 8080
# SIGTERM drains: /readyz 503 for drain_ms, stop accepting, finish in-flight jobs, exit 0.
STOPSIGNAL SIGTERM
# Liveness without curl: bash (Essential in Debian, always in the image) speaks HTTP/1.0 over
# /dev/tcp and checks the status line. Follows BWTHUMB_PORT when that is overridden.
HEALTHCHECK --interval=15s --timeout=3s --start-period=5s --retries=3 \
  CMD ["bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/${BWTHUMB_PORT:-8080} && printf 'GET /healthz HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && read -r -t 2 status <&3 && [[ $status == 'HTTP/1.'?' 200 '* ]]"]
ENTRYPOINT ["/usr/local/bin/bwthumb-server"]
