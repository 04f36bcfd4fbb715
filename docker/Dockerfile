# One image for the daemon (`mios serve`) and the learning service (`mios-learn`).
# Build from the repository root:  docker build -f docker/Dockerfile -t mios .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /opt/mios
# the package as pyproject.toml declares it (mios*, services*; TOML and proto package data)
COPY pyproject.toml README.md ./
COPY mios ./mios
COPY services ./services
COPY proto ./proto
COPY config ./config
RUN pip install . \
    && useradd --create-home --uid 1000 mios \
    && mkdir -p /data /out && chown mios:mios /data /out

USER mios
ENV XDG_DATA_HOME=/data
# daemon: websocket P, gRPC P+1, UDP telemetry P+2 (P = 12000); learning service: 12100
EXPOSE 12000 12001 12002/udp 12100
CMD ["mios", "serve", "--host", "0.0.0.0", "--mode", "fast"]
