"""The cell's stage over OPC UA: the link's state, connecting, and the explicit trust of
the PLC's certificate (its thumbprint checked on the PLC first)."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel, Field

from backend.api._http import http_errors
from backend.deps import Auth, PlcStatusDep, StageDep
from backend.schemas import PlcServerStatus, StageStatusModel

router = APIRouter(prefix="/api/stage", tags=["stage"])


class TrustCertificate(BaseModel):
    certificate: str = Field(..., min_length=8, max_length=200,
                             description="the thumbprint (SHA-256) of the certificate the "
                                         "PLC presented, as GET /api/stage shows it",
                             pattern=r"^[0-9A-Fa-f:]+$")


@router.get("", response_model=StageStatusModel)
def stage_status(stage: StageDep) -> StageStatusModel:
    """The link to the PLC: endpoint, security, connected, position, ready, fault,
    frame → setpoint latency, the certificate presented and whether it is trusted."""
    return stage.status()


@router.post("/connect", response_model=StageStatusModel, dependencies=[Auth])
def connect(stage: StageDep) -> StageStatusModel:
    """Connect (again, after a fault): 409 naming the endpoint, node or setting when the
    PLC cannot be used (unreachable, a wrong node or type, the certificate not trusted,
    the user refused, no stage configured)."""
    with http_errors():
        stage.connect()
    return stage.status()


@router.post("/disconnect", response_model=StageStatusModel, dependencies=[Auth])
def disconnect(stage: StageDep) -> StageStatusModel:
    """Stop the axes and close the link."""
    stage.disconnect()
    return stage.status()


@router.post("/trust", response_model=StageStatusModel, dependencies=[Auth])
def trust(body: TrustCertificate, stage: StageDep) -> StageStatusModel:
    """Trust the certificate the PLC presented at the last connect (422 if the thumbprint
    is not that one's), then connect."""
    with http_errors():
        stage.trust(body.certificate)
        stage.connect()
    return stage.status()


plc_router = APIRouter(prefix="/api/plc", tags=["stage"])


@plc_router.get("", response_model=PlcServerStatus)
def plc_server(status: PlcStatusDep) -> PlcServerStatus:
    """seamteach's own OPC UA server for the PLC: its endpoint, the job's state, the
    connections open (``serving`` false: SEAMTEACH_PLC_SERVER_PORT is not set)."""
    return status
