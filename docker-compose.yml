# yarnfit on PostgreSQL and Redis: `docker compose up -d --build`, then
# `docker compose exec api yarnfit apikey create NAME` and use http://localhost:8000.
# The migrate service runs `alembic upgrade head` once; api and worker start after it.
# More workers: `docker compose up -d --scale worker=4` (or start workers on other machines
# with the same DATABASE_URL, REDIS_URL and a shared BLOB_DIR). A worker consumes every queue,
# yarnfit.fits, yarnfit.renders and yarnfit.textiles; add `-Q yarnfit.renders` for one that only
# renders previews.

x-yarnfit: &yarnfit
  build: .
  image: yarnfit:latest
  environment: &env
    DATABASE_URL: postgresql+psycopg://yarnfit:yarnfit@postgres:5432/yarnfit
    REDIS_URL: redis://redis:6379/0
    YARNFIT_HOME: /data
    BLOB_DIR: /data/blobs
  volumes:
    - yarnfit-data:/data
  restart: unless-stopped

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: yarnfit
      POSTGRES_PASSWORD: yarnfit
      POSTGRES_DB: yarnfit
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U yarnfit -d yarnfit"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  redis:
    image: redis:7
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  migrate:
    <<: *yarnfit
    command: ["alembic", "upgrade", "head"]
    restart: "no"
    depends_on:
      postgres:
        condition: service_healthy

  api:
    <<: *yarnfit
    command: ["uvicorn", "api.main:app", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    ports:
      - "8000:8000"
    depends_on:
      migrate:
        condition: service_completed_successfully
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c",
             "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=4)"]
      interval: 10s
      timeout: 5s
      retries: 10
      start_period: 10s

  worker:
    <<: *yarnfit
    command: ["celery", "-A", "worker.celery_app", "worker", "--concurrency", "2", "--loglevel", "INFO"]
    depends_on:
      migrate:
        condition: service_completed_successfully
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD-SHELL", "celery -A worker.celery_app inspect ping -d celery@$$HOSTNAME --timeout 5"]
      interval: 30s
      timeout: 15s
      retries: 5
      start_period: 20s

volumes:
  postgres-data:
  redis-data:
  yarnfit-data:
