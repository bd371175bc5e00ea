FROM python:3.11-slim
WORKDIR /app
ENV PYTHONUNBUFFERED=1 SEAMTEACH_DATA_DIR=/data
COPY pyproject.toml README.md ./
COPY core ./core
COPY calibration ./calibration
COPY backend ./backend
COPY frontend ./frontend
RUN pip install --no-cache-dir .
VOLUME ["/data"]
# 8000: REST API, 8080: the viser console
EXPOSE 8000 8080
CMD ["seamteach", "serve", "--host", "0.0.0.0", "--api-port", "8000", "--viser-port", "8080"]
