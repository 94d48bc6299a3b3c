# semmap service image: the package installed from this repository by the same script the README and CI
# run (scripts/setup.sh), `semmap serve` as entrypoint, a health check on /api/health, a non-root user.
# Build from the repository root:  docker build -f docker/Dockerfile -t semmap .
# tests/hardening/test_docker_files.py keeps these commands equal to the README's and lints this file.
FROM python:3.11-slim

RUN useradd --create-home --uid 1000 semmap \
 && mkdir -p /data \
 && chown semmap:semmap /data
WORKDIR /opt/semmap
COPY --chown=semmap:semmap pyproject.toml README.md LICENSE ./
COPY --chown=semmap:semmap scripts ./scripts
COPY --chown=semmap:semmap mapping ./mapping
COPY --chown=semmap:semmap server ./server
COPY --chown=semmap:semmap web ./web

USER 1000:1000
# The README's install step, verbatim: .venv/ in the checkout, the package installed editable from it.
RUN bash scripts/setup.sh
ENV PATH=/opt/semmap/.venv/bin:$PATH \
    SEMMAP_DATA_DIR=/data
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s \
  CMD ["python", "-c", "import urllib.request,sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/health').status == 200 else 1)"]
# 0.0.0.0 inside the container only; docker-compose.yml publishes the port on the host's loopback.
ENTRYPOINT ["semmap", "serve", "--host", "0.0.0.0", "--port", "8000", "--data", "/data"]
