# bondcal: one image for every role (API and dispatcher, Dask scheduler, Dask workers).
# Build from the repository root:  docker build -f docker/Dockerfile -t bondcal .
ARG PYTHON_IMAGE=python:3.11-slim-bookworm

FROM ${PYTHON_IMAGE} AS build
RUN python -m venv /opt/bondcal
COPY docker/requirements.lock /tmp/requirements.lock
RUN /opt/bondcal/bin/pip install --no-cache-dir --no-deps -r /tmp/requirements.lock
WORKDIR /src
COPY pyproject.toml README.md ./
COPY service ./service
COPY dem_core ./dem_core
COPY doe ./doe
COPY storage ./storage
RUN /opt/bondcal/bin/pip install --no-cache-dir --no-deps . \
    && /opt/bondcal/bin/pip check

FROM ${PYTHON_IMAGE}
RUN useradd --create-home --uid 10001 bondcal \
    && mkdir -p /var/cache/bondcal \
    && chown bondcal:bondcal /var/cache/bondcal
COPY --from=build /opt/bondcal /opt/bondcal
COPY docker/entrypoint.sh /usr/local/bin/bondcal-entrypoint
ENV PATH=/opt/bondcal/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    BONDCAL_NUMBA_CACHE=/var/cache/bondcal/numba \
    BONDCAL_SPECIMEN_CACHE=/var/cache/bondcal/specimens
USER bondcal
WORKDIR /home/bondcal
VOLUME ["/var/cache/bondcal"]
EXPOSE 8000 8786
HEALTHCHECK --interval=30s --timeout=10s --start-period=120s --retries=3 \
    CMD ["bondcal", "health", "--url", "http://127.0.0.1:8000"]
ENTRYPOINT ["bondcal-entrypoint"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000"]
