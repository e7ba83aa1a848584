# bondcal past one machine: the API and dispatcher, a Dask scheduler, N Dask workers and
# PostgreSQL. Configured only through environment variables (see the README, "Deployment"):
#   BONDCAL_DB_PASSWORD   (required) PostgreSQL password of the bondcal user
#   BONDCAL_API_TOKEN     (required) bearer token of the REST API
#   BONDCAL_WORKER_CONTAINERS  worker containers (default 2)
#   BONDCAL_WORKER_PROCESSES  worker processes per container (default 2)
#   BONDCAL_PORT          host port of the API (default 8000)
#   BONDCAL_TLS_DIR       folder with ca.pem, cert.pem, key.pem for Dask TLS (default ./certs)
# Start:  docker compose -f docker/compose.yaml up --build
x-bondcal: &bondcal
  image: bondcal:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
  environment: &tls
    BONDCAL_DASK_TLS_CA_FILE: /certs/ca.pem
    BONDCAL_DASK_TLS_CERT: /certs/cert.pem
    BONDCAL_DASK_TLS_KEY: /certs/key.pem
  volumes:
    - ${BONDCAL_TLS_DIR:-./certs}:/certs:ro
    - cache:/var/cache/bondcal

services:
  postgres:
    image: postgres:16-bookworm
    environment:
      POSTGRES_USER: bondcal
      POSTGRES_DB: bondcal
      POSTGRES_PASSWORD: ${BONDCAL_DB_PASSWORD:?set BONDCAL_DB_PASSWORD}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U bondcal -d bondcal"]
      interval: 5s
      retries: 20

  scheduler:
    <<: *bondcal
    command: ["scheduler", "--host", "0.0.0.0", "--port", "8786"]
    healthcheck:
      disable: true

  worker:
    <<: *bondcal
    command: ["worker", "tls://scheduler:8786", "--nworkers", "${BONDCAL_WORKER_PROCESSES:-2}"]
    depends_on: [scheduler]
    deploy:
      replicas: ${BONDCAL_WORKER_CONTAINERS:-2}
    healthcheck:
      disable: true

  api:
    <<: *bondcal
    command: ["serve", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      <<: *tls
      BONDCAL_DATABASE_URL: postgresql+psycopg://bondcal:${BONDCAL_DB_PASSWORD:?set BONDCAL_DB_PASSWORD}@postgres:5432/bondcal
      BONDCAL_SCHEDULER: tls://scheduler:8786
      BONDCAL_API_TOKEN: ${BONDCAL_API_TOKEN:?set BONDCAL_API_TOKEN}
    ports:
      - "${BONDCAL_PORT:-8000}:8000"
    depends_on:
      postgres:
        condition: service_healthy
      scheduler:
        condition: service_started

volumes:
  pgdata: {}
  cache: {}
