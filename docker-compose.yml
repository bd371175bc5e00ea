# docker compose up                    the console on one machine (SQLite in the data volume)
# docker compose --profile cluster up  adds PostgreSQL, a Dask scheduler and workers, and a
#                                      console on them (port 8001); archive re-evaluation:
#   docker compose --profile cluster run --rm batch \
#       seamteach batch replay /archive --out /results/run-1 --scheduler tcp://dask-scheduler:8786
services:
  seamteach:
    build: .
    image: seamteach:latest
    command: ["seamteach", "serve", "--host", "0.0.0.0", "--api-port", "8000"]
    ports:
      - "8000:8000"  # REST API and the console at /console/
    environment:
      SEAMTEACH_DATA_DIR: /data
      # required: reachable from other machines, every control needs the token
      SEAMTEACH_API_TOKEN: ${SEAMTEACH_API_TOKEN:?set SEAMTEACH_API_TOKEN (a long random string)}
      # the names browsers reach this machine by (other Host headers are refused)
      SEAMTEACH_ALLOWED_HOSTS: ${SEAMTEACH_ALLOWED_HOSTS:?set SEAMTEACH_ALLOWED_HOSTS (e.g. cell7.plant.example,10.0.0.7)}
    volumes:
      - seamteach-data:/data
    restart: unless-stopped

  # -- the cluster profile ------------------------------------------------------------
  postgres:
    profiles: ["cluster"]
    image: postgres:16
    environment:
      POSTGRES_USER: seamteach
      POSTGRES_DB: seamteach
      POSTGRES_PASSWORD: ${SEAMTEACH_DB_PASSWORD:?set SEAMTEACH_DB_PASSWORD for the cluster's database}
    volumes:
      - seamteach-pg:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U seamteach -d seamteach"]
      interval: 5s
      retries: 12
    restart: unless-stopped

  dask-scheduler:
    profiles: ["cluster"]
    image: seamteach:latest
    command: ["dask", "scheduler", "--port", "8786", "--dashboard-address", ":8787"]
    ports:
      # the Dask dashboard has no authentication: published on this machine's loopback
      # only (reach it from elsewhere through an SSH tunnel)
      - "127.0.0.1:8787:8787"
    restart: unless-stopped

  dask-worker:
    profiles: ["cluster"]
    image: seamteach:latest
    # one single-threaded process per core; the archive and results at the same paths
    # as for the client (seamteach batch), on shared volumes
    command: ["dask", "worker", "tcp://dask-scheduler:8786", "--nworkers", "auto",
              "--nthreads", "1"]
    environment:
      # glibc's adaptive allocator (backend/services/batch.py: WORKER_ENV), set before start
      MALLOC_MMAP_THRESHOLD_: "33554432"
      MALLOC_TRIM_THRESHOLD_: "67108864"
      OMP_NUM_THREADS: "1"
    volumes:
      - seamteach-archive:/archive:ro
      - seamteach-results:/results
    depends_on: [dask-scheduler]
    deploy:
      replicas: 2
    restart: unless-stopped

  seamteach-cluster:
    profiles: ["cluster"]
    image: seamteach:latest
    command: ["seamteach", "serve", "--host", "0.0.0.0", "--api-port", "8000"]
    ports:
      - "8001:8000"  # the console whose taught paths live in PostgreSQL
    environment:
      SEAMTEACH_DATA_DIR: /data
      SEAMTEACH_API_TOKEN: ${SEAMTEACH_API_TOKEN:?set SEAMTEACH_API_TOKEN (a long random string)}
      SEAMTEACH_ALLOWED_HOSTS: ${SEAMTEACH_ALLOWED_HOSTS:?set SEAMTEACH_ALLOWED_HOSTS (e.g. cell7.plant.example,10.0.0.7)}
      SEAMTEACH_DATABASE_URL: postgresql+psycopg://seamteach:${SEAMTEACH_DB_PASSWORD}@postgres:5432/seamteach
    volumes:
      - seamteach-cluster-data:/data
    depends_on:
      postgres:
        condition: service_healthy
    restart: unless-stopped

  batch:
    profiles: ["cluster"]
    image: seamteach:latest
    command: ["seamteach", "batch", "--help"]
    volumes:
      - seamteach-archive:/archive:ro
      - seamteach-results:/results
    depends_on: [dask-scheduler, dask-worker]

volumes:
  seamteach-data:
  seamteach-cluster-data:
  seamteach-pg:
  seamteach-archive:
  seamteach-results:
