# daemon + replay + record: the README demo as three containers.
#
#   docker compose -f docker/compose.yaml up --build --abort-on-container-exit
#
# `replay` plays the bundled recording with simulated long occlusions into the
# daemon; `record` writes the repaired stream to ./out/repaired.c3d (with each
# marker's state in ./out/states.csv) and prints the accuracy against the
# original and the latency summary. The record container exits when the stream
# ends, which stops the others.
name: mend
services:
  mendd:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: mend:latest
    command: ["--ingest", "tcp://0.0.0.0:7001", "--publish", "tcp://0.0.0.0:7002",
              "--control", "tcp://0.0.0.0:7003", "--lookahead-ms", "100"]
    stop_signal: SIGTERM
    healthcheck:
      test: ["CMD", "/usr/local/bin/mend", "status", "--control", "tcp://127.0.0.1:7003"]
      interval: 2s
      timeout: 3s
      retries: 15

  record:
    image: mend:latest
    depends_on:
      mendd:
        condition: service_healthy
    entrypoint: ["/usr/local/bin/mend"]
    command: ["record", "--from", "tcp://mendd:7002", "--stream", "demo",
              "--out", "/out/repaired.c3d", "--states", "/out/states.csv",
              "--truth", "/usr/share/mend/data/85_02.c3d", "--timeout-ms", "60000"]
    user: "0"  # writes into the bind-mounted ./out
    volumes:
      - ./out:/out

  replay:
    image: mend:latest
    depends_on:
      mendd:
        condition: service_healthy
    entrypoint: ["/bin/sh", "-c"]
    # Give the recorder a moment to subscribe (PUB/SUB drops what is published before).
    command: ["sleep 2 && exec /usr/local/bin/mend replay /usr/share/mend/data/85_02.c3d --to tcp://mendd:7001 --stream demo --speed 1 --occlude long --seed 1"]
