# One image for the api, the worker and the one-shot migrate service of docker-compose.yml.
# three.js for the dashboard, from npm at the version run.sh pins
FROM node:20-slim AS three
WORKDIR /app
COPY run.sh ./
RUN mkdir -p api/dashboard_static && bash run.sh vendor

FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 \
    YARNFIT_HOME=/data BLOB_DIR=/data/blobs

WORKDIR /app
COPY pyproject.toml README.md alembic.ini ./
COPY core ./core
COPY store ./store
COPY api ./api
COPY --from=three /app/api/dashboard_static/ ./api/dashboard_static/
COPY worker ./worker
COPY migrations ./migrations
# editable, so that store.migrate finds alembic.ini and migrations/ next to the packages
RUN pip install -e . && useradd --create-home --uid 1000 yarnfit && mkdir -p /data \
    && chown yarnfit /data

USER yarnfit
EXPOSE 8000
CMD ["uvicorn", "api.main:app", "--host", "0.0.0.0", "--port", "8000"]
