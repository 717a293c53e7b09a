# LaneRCNN server with a one-shot ingest job, from the repository root:
#
#   docker compose -f docker/compose.yaml up --build
#
# ./models must hold lanercnn_interaction.safetensors (the trainer's output;
# see docs/model.md). The `ingest` job waits until the server is healthy,
# uploads the shipped demo map through MapService.IngestMap (with the bearer
# token) and exits; the store lives in the `maps` volume, so it survives
# restarts. The token is a compose secret, never an environment value in
# this file.
name: lanercnn

services:
  server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: lanercnn-server:latest
    command:
      - --listen=0.0.0.0:50051
      - --metrics-listen=0.0.0.0:9090
      - --store=/data/maps.db
      - --weights=/models/lanercnn_interaction.safetensors
      - --auth-token-file=/run/secrets/lanercnn_token
      - --log-format=json
    ports:
      - "127.0.0.1:50051:50051"
      - "127.0.0.1:9090:9090"
    volumes:
      - maps:/data
      - ../models:/models:ro
    secrets:
      - lanercnn_token
    stop_signal: SIGTERM
    stop_grace_period: 40s   # drain_timeout_seconds (30) plus margin.
    healthcheck:
      test: ["CMD", "lanercnn-client", "--server", "127.0.0.1:50051", "--timeout", "2", "health"]
      interval: 10s
      timeout: 3s
      start_period: 60s
      retries: 3
    restart: unless-stopped

  ingest:
    image: lanercnn-server:latest
    depends_on:
      server:
        condition: service_healthy
    entrypoint: ["lanercnn-client"]
    command:
      - --server=server:50051
      - --token-file=/run/secrets/lanercnn_token
      - --timeout=300
      - maps
      - ingest
      - /usr/share/lanercnn/demo_intersection.osm
    secrets:
      - lanercnn_token
    restart: "no"

volumes:
  maps: {}

secrets:
  lanercnn_token:
    file: ./lanercnn_token.txt   # Create it: openssl rand -hex 32 > docker/lanercnn_token.txt
