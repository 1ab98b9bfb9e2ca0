# mendd image: Debian 12, the same install script as the README and CI, a
# release build, then a slim runtime stage with mendd and mend only.
#
#   docker build -f docker/Dockerfile -t mend .
#   docker run --rm -p 7001-7003:7001-7003 mend
#
# The daemon binds all interfaces inside the container (the container's
# loopback is unreachable from outside); publish the ports only to trusted
# networks: without CURVE, anyone who reaches them can send or read frames.
FROM debian:12 AS build
ENV DEBIAN_FRONTEND=noninteractive
WORKDIR /src
# The install script alone first, so the package layer is cached across source changes.
COPY scripts/install-deps.sh scripts/install-deps.sh
RUN apt-get update -qq && apt-get install -y -qq --no-install-recommends ca-certificates \
    && bash scripts/install-deps.sh \
    && rm -rf /var/lib/apt/lists/*
COPY . .
RUN rm -rf build build-* \
    && cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DMEND_BUILD_TESTS=OFF -DMEND_BUILD_BENCHMARKS=OFF \
    && cmake --build build -j"$(nproc)" --target mendd mend \
    && cmake --install build --prefix /opt/mend

FROM debian:12-slim AS runtime
ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update -qq \
    && apt-get install -y -qq --no-install-recommends libzmq5 libprotobuf32 libspdlog1.10 libfmt9 \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --no-create-home --shell /usr/sbin/nologin mend
COPY --from=build /opt/mend/bin/mendd /opt/mend/bin/mend /usr/local/bin/
COPY --from=build /src/data/85_02.c3d /usr/share/mend/data/85_02.c3d
USER mend
EXPOSE 7001 7002 7003
ENTRYPOINT ["/usr/local/bin/mendd"]
CMD ["--ingest", "tcp://0.0.0.0:7001", "--publish", "tcp://0.0.0.0:7002", "--control", "tcp://0.0.0.0:7003"]
