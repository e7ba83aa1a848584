"""HTTP client of a running bondcal service, for ``bondcal watch`` and ``bondcal submit``.

Every failure to talk to the service (unreachable, an HTTP error status, a
reply that is not JSON) is raised as :class:`ClientError` with a one-line
message; the command line prints it and exits with status 2.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator

import httpx

from service.api import API_PREFIX as API


class ClientError(Exception):
    """The service could not be reached or refused a request; the message is one line."""


class ServiceUnreachable(ClientError):
    """The service did not answer (down, restarting) or answered 503 (busy database)."""


def connect(url: str, token: str | None = None,
            timeout_s: float = 30.0) -> httpx.Client:
    """An ``httpx.Client`` for the service at ``url``, with the bearer ``token`` if given."""
    headers = {"authorization": f"Bearer {token}"} if token else {}
    return httpx.Client(base_url=url.rstrip("/"), headers=headers, timeout=timeout_s)


def _failure(response: httpx.Response) -> ClientError:
    try:
        body = response.json()
        detail = body.get("detail") or body.get("title") if isinstance(body, dict) else None
    except ValueError:
        detail = None
    detail = str(detail or response.text.strip() or response.reason_phrase)
    detail = " ".join(detail.split())
    return ClientError(f"{response.request.method} {response.request.url.path}: "
                       f"HTTP {response.status_code}: {detail}")


def _unreachable(client: httpx.Client, error: httpx.HTTPError) -> ClientError:
    return ServiceUnreachable(f"cannot talk to the service at {client.base_url}: "
                       f"{type(error).__name__}: {error}".rstrip(": "))


def request_json(client: httpx.Client, method: str, path: str, **kwargs) -> dict:
    """The JSON reply to ``method path``; a ClientError for any failure."""
    try:
        response = client.request(method, path, **kwargs)
    except httpx.HTTPError as error:
        raise _unreachable(client, error) from None
    if response.status_code == 503:
        raise ServiceUnreachable(str(_failure(response)))
    if response.is_error:
        raise _failure(response)
    try:
        return response.json()
    except ValueError:
        raise ClientError(f"{method} {path}: the reply is not JSON") from None


def get_design(client: httpx.Client, design_id: int) -> dict:
    """``GET /designs/{id}``: the design with its run counts and ``finished_fraction``."""
    return request_json(client, "GET", f"{API}/designs/{design_id}")


def create_design(client: httpx.Client, study_id: int, body: dict) -> dict:
    """``POST /studies/{id}/designs`` with ``body`` (a ``DesignIn``); the created design."""
    return request_json(client, "POST", f"{API}/studies/{study_id}/designs", json=body)


def design_events(client: httpx.Client, design_id: int, interval_s: float = 0.5
                  ) -> Iterator[dict]:
    """The design statuses of the server-sent-events stream, as they arrive.

    An HTTP error status on opening is a ClientError; a connection that drops
    later raises the ``httpx.TransportError`` (the caller decides to poll).
    """
    with client.stream("GET", f"{API}/designs/{design_id}/events",
                       params={"interval_s": interval_s}) as response:
        if response.is_error:
            response.read()
            raise _failure(response)
        data: list[str] = []
        for line in response.iter_lines():
            if line.startswith("data:"):
                data.append(line[5:].removeprefix(" "))
            elif not line and data:
                yield json.loads("\n".join(data))
                data = []
        if data:
            yield json.loads("\n".join(data))


RECONNECT_S = 600.0


def patiently(fetch: Callable[[], dict], interval_s: float = 2.0,
              reconnect_s: float = RECONNECT_S, sleep: Callable[[float], None] = time.sleep,
              on_wait: Callable[[], None] | None = None) -> dict:
    """``fetch()``, tried again every ``interval_s`` while the service does not answer
    (restarting, or its database busy) for up to ``reconnect_s``: designs and campaigns
    live in the database and go on when the service is back."""
    lost_since = None
    while True:
        try:
            return fetch()
        except ServiceUnreachable:
            lost_since = lost_since or time.monotonic()
            if time.monotonic() - lost_since > reconnect_s:
                raise
            if on_wait:
                on_wait()
            sleep(interval_s)


def is_finished(design: dict) -> bool:
    """Whether every run of the design has finished (succeeded, failed or cancelled)."""
    return design["finished_fraction"] >= 1.0


def all_succeeded(design: dict) -> bool:
    """Whether every run of a finished design succeeded."""
    return all(state == "succeeded" for state, n in design["counts"].items() if n)


def watch_design(client: httpx.Client, design_id: int, on_status: Callable[[dict], None],
                 interval_s: float = 0.5, sleep: Callable[[float], None] = time.sleep
                 ) -> dict:
    """Follow a design until it finishes; ``on_status`` gets every status seen.

    The event stream is followed first; if it drops, or ends before the design
    has finished, the design status endpoint is polled every ``interval_s``
    instead, through a service restart (:func:`patiently`).  Returns the last status
    (the finished design).
    """
    status = get_design(client, design_id)
    on_status(status)
    if is_finished(status):
        return status
    try:
        for status in design_events(client, design_id, interval_s):
            on_status(status)
            if is_finished(status):
                return status
    except (httpx.TransportError, json.JSONDecodeError, ServiceUnreachable):
        pass
    while True:
        sleep(interval_s)
        status = patiently(lambda: get_design(client, design_id), interval_s, sleep=sleep)
        on_status(status)
        if is_finished(status):
            return status


class ProgressBar:
    """A tqdm bar of a design's progress: runs' loading paths done, counts as postfix."""

    def __init__(self, design_id: int, file=None) -> None:
        self.design_id, self.file = design_id, file
        self.bar = None

    def __call__(self, design: dict) -> None:
        """Show one design status (an event, or a polled status without ``progress``).

        The bar appears with the first status, so a design that cannot be read
        leaves no empty bar behind.
        """
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=1, desc=f"design {self.design_id}", file=self.file,
                            unit="run", bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                                                   "{n:.2f}/{total} runs [{elapsed}{postfix}]")
        total = max(1, design["runs"])
        done = 1.0 if is_finished(design) else design.get("progress",
                                                           design["finished_fraction"])
        counts = design["counts"]
        self.bar.total = total
        self.bar.n = max(self.bar.n, done * total)
        postfix = {s: counts.get(s, 0) for s in ("succeeded", "failed", "running", "queued")}
        if design.get("external"):
            postfix = {"succeeded": counts.get("succeeded", 0),
                       "awaiting uploaded results": counts.get("queued", 0)}
        if counts.get("cancelled"):
            postfix["cancelled"] = counts["cancelled"]
        self.bar.set_postfix(postfix)

    def close(self) -> None:
        """Draw the last state and end the bar's line."""
        if self.bar is not None:
            self.bar.close()
