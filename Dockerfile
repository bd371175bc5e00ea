FROM python:3.11-slim
WORKDIR /app
# the compiled vision kernels: prepared at the build (seamteach prepare-kernels), where the
# unprivileged server can read them (and add to them)
ENV PYTHONUNBUFFERED=1 SEAMTEACH_DATA_DIR=/data NUMBA_CACHE_DIR=/var/cache/seamteach/kernels
COPY pyproject.toml README.md ./
COPY core ./core
COPY calibration ./calibration
COPY backend ./backend
COPY frontend ./frontend
RUN pip install --no-cache-dir ".[basler,batch,postgres,robots]"
# the server runs as an unprivileged user that owns only its data folder
RUN useradd --system --uid 10001 --no-create-home --home-dir /data seamteach \
    && mkdir -p /data "$NUMBA_CACHE_DIR" && seamteach prepare-kernels \
    && chown seamteach /data && chown -R seamteach "$NUMBA_CACHE_DIR"
USER seamteach
VOLUME ["/data"]
# 8000: the REST API and the console (/console/); bound beyond the loopback, the server
# refuses to start without SEAMTEACH_API_TOKEN (docker run -e SEAMTEACH_API_TOKEN=...),
# and browsers must name it by a host in SEAMTEACH_ALLOWED_HOSTS (DNS rebinding)
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 CMD \
    ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4).status != 200)"]
CMD ["seamteach", "serve", "--host", "0.0.0.0", "--api-port", "8000"]
