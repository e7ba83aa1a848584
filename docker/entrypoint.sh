#!/bin/sh
# Entry point of the bondcal image: make the cache folders, then run `bondcal ROLE ...`
# (serve, scheduler, worker, calibrate, report, ...). Works outside a container too.
set -eu
for folder in "${BONDCAL_NUMBA_CACHE:-}" "${BONDCAL_SPECIMEN_CACHE:-}"; do
  if [ -n "$folder" ]; then mkdir -p "$folder"; fi
done
if [ "$#" -eq 0 ]; then set -- serve --host 0.0.0.0 --port 8000; fi
exec bondcal "$@"
