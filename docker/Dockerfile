# semmap service image: the package installed from this repository, `semmap serve` as entrypoint.
# Build from the repository root:  docker build -f docker/Dockerfile -t semmap .
FROM python:3.11-slim

RUN useradd --create-home --uid 1000 semmap
WORKDIR /opt/semmap
COPY pyproject.toml README.md LICENSE ./
COPY mapping ./mapping
COPY server ./server
COPY web ./web
RUN pip install --no-cache-dir -e .

USER semmap
ENV SEMMAP_DATA_DIR=/data
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s \
  CMD python -c "import urllib.request,sys; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/health').status == 200 else 1)"
ENTRYPOINT ["semmap", "serve", "--host", "0.0.0.0", "--port", "8000", "--data", "/data"]
