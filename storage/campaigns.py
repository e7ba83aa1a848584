"""Campaigns: creation, read-back and guarded advancement.

A campaign moves from stage to stage by :func:`advance`, one transaction that
checks the version it was read at, stores the stage outputs, creates the next
stage's designs with their runs and moves the stage on.  A process that read an
older version changes nothing (it gets ``None``), so a restart or a second
service process never creates a stage's designs twice.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from sqlalchemy import select, update

from storage.database import Database
from storage.models import CampaignRow
from storage.studies import DesignSpec, add_design


def create_campaign(db: Database, study_id: int, settings: dict, stage: str) -> int:
    """Insert a running campaign at its first stage; returns its id."""
    with db.write() as session:
        row = CampaignRow(study_id=study_id, state="running", stage=stage, version=0,
                          settings=settings, designs={}, outputs={},
                          created_unix_s=time.time())
        session.add(row)
        session.flush()
        return row.id


def _as_dict(row: CampaignRow) -> dict:
    return {"id": row.id, "study_id": row.study_id, "state": row.state, "stage": row.stage,
            "version": row.version, "settings": row.settings, "designs": row.designs,
            "outputs": row.outputs, "error": row.error,
            "expected_wall_s": row.expected_wall_s, "created_unix_s": row.created_unix_s,
            "finished_unix_s": row.finished_unix_s}


def get_campaign(db: Database, campaign_id: int) -> dict | None:
    """One campaign as plain data, or None."""
    with db.read() as session:
        row = session.get(CampaignRow, campaign_id)
        return _as_dict(row) if row is not None else None


def running_campaign_ids(db: Database) -> list[int]:
    """Ids of every campaign still running, oldest first."""
    with db.read() as session:
        return list(session.execute(select(CampaignRow.id).where(
            CampaignRow.state == "running").order_by(CampaignRow.id)).scalars())


def list_campaigns(db: Database, study_id: int | None = None) -> list[dict]:
    """Every campaign (of one study, if given), oldest first."""
    with db.read() as session:
        query = select(CampaignRow).order_by(CampaignRow.id)
        if study_id is not None:
            query = query.where(CampaignRow.study_id == study_id)
        return [_as_dict(r) for r in session.execute(query).scalars()]


def advance(db: Database, campaign_id: int, version: int, *, stage: str | None = None,
            outputs: dict | None = None, new_designs: Sequence[tuple[str, DesignSpec]] = (),
            state: str | None = None, error: str | None = None,
            expected_wall_s: float | None = None) -> dict | None:
    """Apply one step to a campaign read at ``version``, atomically; None if it moved on.

    ``outputs`` are merged into the stored outputs by stage name; each
    ``(label, design)`` of ``new_designs`` is created and its id appended to
    ``designs[label]``.  Nothing is written when the version no longer matches.
    """
    with db.write() as session:
        row = session.get(CampaignRow, campaign_id)
        if row is None or row.version != version or row.state != "running":
            return None
        designs = {k: list(v) for k, v in row.designs.items()}
        for label, spec in new_designs:
            designs.setdefault(label, []).append(add_design(session, row.study_id, spec))
        values: dict = {"version": version + 1, "designs": designs}
        if outputs:
            values["outputs"] = {**row.outputs, **outputs}
        if stage is not None:
            values["stage"] = stage
        if state is not None:
            values["state"] = state
            if state != "running":
                values["finished_unix_s"] = time.time()
        if error is not None:
            values["error"] = error
        if expected_wall_s is not None:
            values["expected_wall_s"] = expected_wall_s
        done = session.execute(update(CampaignRow).where(
            CampaignRow.id == campaign_id, CampaignRow.version == version).values(**values))
        if done.rowcount != 1:
            raise RuntimeError(f"campaign {campaign_id} changed during its update")
    return get_campaign(db, campaign_id)

