FROM python:3.11-slim
WORKDIR /app
ENV PYTHONUNBUFFERED=1 SEAMTEACH_DATA_DIR=/data
COPY pyproject.toml README.md ./
COPY core ./core
COPY calibration ./calibration
COPY backend ./backend
COPY frontend ./frontend
RUN pip install --no-cache-dir ".[basler,batch,postgres]"
VOLUME ["/data"]
# 8000: the REST API and the console (/console/); bound beyond the loopback, the server
# refuses to start without SEAMTEACH_API_TOKEN (docker run -e SEAMTEACH_API_TOKEN=...)
EXPOSE 8000
CMD ["seamteach", "serve", "--host", "0.0.0.0", "--api-port", "8000"]
