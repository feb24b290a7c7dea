# The pedestal console: REST/WebSocket API and dashboard on 8000, 3D view (viser) on 8080,
# Hamlib rotctld on 4533. Build from the repository root:
#   docker build -f docker/Dockerfile -t pedestal .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    NUMBA_CACHE_DIR=/var/cache/pedestal/numba \
    PEDESTAL_DATA_DIR=/data

WORKDIR /app
COPY pyproject.toml README.md ./
COPY pedestal_core ./pedestal_core
COPY backend ./backend
COPY frontend_static ./frontend_static
RUN pip install . \
    && useradd --system --create-home --uid 10001 --groups dialout pedestal \
    && mkdir -p /data /var/cache/pedestal/numba \
    && chown -R pedestal:pedestal /data /var/cache/pedestal

USER pedestal
VOLUME ["/data"]
EXPOSE 8000 8080 4533

# The token comes from PEDESTAL_TOKEN: the service refuses to bind 0.0.0.0 without one.
HEALTHCHECK --interval=15s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; r = urllib.request.Request('http://127.0.0.1:8000/api/v1/health', headers={'Authorization': 'Bearer ' + os.environ.get('PEDESTAL_TOKEN', '')}); urllib.request.urlopen(r, timeout=4)"]

ENTRYPOINT ["pedestal"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/data"]
