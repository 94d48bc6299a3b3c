# semmap on one host: the service and its data volume; `--profile cluster` adds a Dask scheduler and a worker.
#   docker compose -f docker/docker-compose.yml up                     # service only, local job runner
#   SEMMAP_JOB_RUNNER=dask SEMMAP_SCHEDULER=tcp://scheduler:8786 \
#     docker compose -f docker/docker-compose.yml --profile cluster up # jobs and map-batch on the cluster
# Ports are published on the host's loopback only; put a TLS proxy in front to serve beyond it.
# tests/hardening/test_docker_files.py checks this file against the Dockerfile and the CLI.
name: semmap

services:
  server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: semmap:latest
    environment:
      SEMMAP_TOKEN: ${SEMMAP_TOKEN:-}
      SEMMAP_JOB_RUNNER: ${SEMMAP_JOB_RUNNER:-local}
      SEMMAP_SCHEDULER: ${SEMMAP_SCHEDULER:-}
    volumes:
      - semmap-data:/data
    ports:
      - "127.0.0.1:8000:8000"
    restart: unless-stopped

  scheduler:
    profiles: ["cluster"]
    image: semmap:latest
    entrypoint: ["dask", "scheduler", "--host", "0.0.0.0", "--port", "8786", "--no-dashboard"]
    ports:
      - "127.0.0.1:8786:8786"

  worker:
    profiles: ["cluster"]
    image: semmap:latest
    depends_on: [scheduler]
    # The same image as the server, so a worker imports the same semmap; one thread per process (docs/scale-out.md).
    entrypoint: ["dask", "worker", "tcp://scheduler:8786", "--nworkers", "2", "--nthreads", "1", "--no-dashboard"]
    volumes:
      - semmap-data:/data

volumes:
  semmap-data:
