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
      # the cell's PLC over OPC UA (empty: none); with the sim-plc profile
      # opc.tcp://sim-plc:4840/seamteach/sim-plc/ (trust its certificate in the Cell tab)
      SEAMTEACH_STAGE_ENDPOINT: ${SEAMTEACH_STAGE_ENDPOINT:-}
      SEAMTEACH_STAGE_USER: ${SEAMTEACH_STAGE_USER:-seamteach}
      SEAMTEACH_STAGE_PASSWORD: ${SEAMTEACH_STAGE_PASSWORD:-}
    volumes:
      - seamteach-data:/data
    restart: unless-stopped

  # -- the sim-plc profile: the simulated PLC, a stage served over OPC UA ------------
  # docker compose --profile sim-plc up, with SEAMTEACH_STAGE_ENDPOINT as above
  sim-plc:
    profiles: ["sim-plc"]
    image: seamteach:latest
    command: ["seamteach", "sim-plc", "--host", "0.0.0.0", "--port", "4840",
              "--security", "sign_encrypt", "--user", "seamteach", "--pki", "/plc/pki"]
    environment:
      SEAMTEACH_SIM_PLC_PASSWORD: ${SEAMTEACH_STAGE_PASSWORD:?set SEAMTEACH_STAGE_PASSWORD (the PLC's user seamteach)}
    volumes:
      - seamteach-plc:/plc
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
  seamteach-plc:
  seamteach-cluster-data:
  seamteach-pg:
  seamteach-archive:
  seamteach-results:
