"""seamteach's OPC UA server for the PLC, driven by an asyncua client playing the PLC:
a whole job (StartJob → Preparing → Teaching → Done, the results read), its methods
refused to anonymous sessions, garbage arguments answered with a Bad status and no change,
and a fault mid-seam on the OPC UA stage (the simulated PLC, its own process): Error with
the reason, a new job refused until Acknowledge, then a job again."""

from __future__ import annotations

import asyncio
import math

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.plc.server import NAMESPACE_URI, VARIABLES
from tests.backend.conftest import free_port, make_settings
from tests.support.plc import call, sim_plc
from tests.support.wait import wait_until

USERS = "plc:line-7"
SPEC = {"name": "door 1 mm laser", "thickness_mm": 1.0, "process": "laser welding",
        "limits": {"gap": {"coefficient": 0.1, "cap_mm": 0.08}}}


class Plc:
    """An asyncua client as the PLC's program would use it (unencrypted: the server
    offers it in these tests; Sign & Encrypt is the stage tests')."""

    def __init__(self, endpoint: str, user: str | None = None, password: str = "") -> None:
        from asyncua import Client

        self.client = Client(endpoint, timeout=20)
        if user is not None:
            self.client.set_user(user)
            self.client.set_password(password)

    async def __aenter__(self) -> Plc:
        await self.client.connect()
        ns = await self.client.get_namespace_index(NAMESPACE_URI)
        self.ns = ns
        self.root = await self.client.nodes.objects.get_child([f"{ns}:Seamteach"])
        return self

    async def __aexit__(self, *exc) -> None:
        await self.client.disconnect()

    async def read(self, name: str):
        node = await self.root.get_child([f"{self.ns}:{name}"])
        return await node.read_value()

    async def call(self, method: str, *args):
        from asyncua import ua

        return await self.root.call_method(ua.QualifiedName(method, self.ns), *args)

    async def status_of(self, method: str, *args) -> str:
        """The Bad status a call answers ("Good" when it is accepted)."""
        from asyncua import ua

        try:
            await self.call(method, *args)
        except ua.UaStatusCodeError as exc:
            return type(exc).__name__
        return "Good"

    async def wait_state(self, states: set[str], timeout: float = 120.0) -> str:
        """Wait on the State variable's data changes (a subscription, as a PLC's client
        is told of them) until it is one of ``states``."""
        changes: asyncio.Queue[str] = asyncio.Queue()

        class Handler:
            def datachange_notification(self, node, value, data) -> None:
                changes.put_nowait(value)

        sub = await self.client.create_subscription(20, Handler())
        await sub.subscribe_data_change(await self.root.get_child([f"{self.ns}:State"]))
        try:
            async with asyncio.timeout(timeout):
                while (state := await changes.get()) not in states:
                    pass
                return state
        except TimeoutError:
            raise AssertionError(f"no state in {states}: {await self.read('State')}") \
                from None
        finally:
            await sub.delete()


def _app(tmp_path, **overrides) -> tuple[TestClient, str]:
    port = free_port()
    settings = make_settings(tmp_path, plc_server_port=port, plc_server_security="none",
                             plc_users=USERS, **overrides)
    return TestClient(create_app(settings)), f"opc.tcp://127.0.0.1:{port}/seamteach/"


def test_a_job_from_the_plc_with_its_results_and_what_is_refused(tmp_path, kernels_ready):
    from asyncua import ua

    client, endpoint = _app(tmp_path)
    with client:
        spec = client.post("/api/specs", json=SPEC)
        assert spec.status_code == 201, spec.text

        async def run() -> None:
            async with Plc(endpoint) as anonymous:  # reads, never acts
                assert await anonymous.read("State") == "Idle"
                assert await anonymous.status_of("StartJob", "flat", "s1", "", 2300.0) \
                    == "BadUserAccessDenied"
                node = await anonymous.root.get_child([f"{anonymous.ns}:State"])
                with pytest.raises(ua.UaStatusCodeError):
                    await node.write_value("Done")
            async with Plc(endpoint, "plc", "wrong") as _:
                pass

        with pytest.raises(Exception, match="(?i)identity|denied|user"):
            asyncio.run(run())

        async def job() -> None:
            async with Plc(endpoint, "plc", "line-7") as plc:
                # garbage: a Bad status each, and the state stays Idle
                double = ua.Variant(2300.0, ua.VariantType.Double)
                for args, status in (
                        (("flat", "s1", "", "fast"), "BadTypeMismatch"),
                        (("flat", "s1", "", ua.Variant(math.nan, ua.VariantType.Double)),
                         "BadOutOfRange"),
                        (("flat", "s1", "", 10.0**6), "BadOutOfRange"),
                        (("no such part", "s1", "", double), "BadInvalidArgument"),
                        (("flat", "", "", double), "BadInvalidArgument"),
                        (("flat", "s1", "no such spec", double), "BadInvalidArgument"),
                        (("flat", "s1"), "BadArgumentsMissing")):
                    assert await plc.status_of("StartJob", *args) == status, args
                    assert await plc.read("State") == "Idle"
                state = await plc.root.get_child([f"{plc.ns}:State"])
                with pytest.raises(ua.UaStatusCodeError, match="AccessDenied|NotWritable"):
                    await state.write_value("Done")  # a PLC writing garbage: refused
                assert await plc.read("State") == "Idle"
                assert await plc.status_of("Acknowledge") == "BadInvalidState"
                assert await plc.status_of("Stop") == "BadInvalidState"
                await plc.call("StartJob", "flat", "seam 1", SPEC["name"], double)
                assert await plc.read("State") in ("Preparing", "Teaching", "Done")
                assert await plc.status_of("StartJob", "flat", "s2", "", double) \
                    == "BadInvalidState"  # one job at a time
                assert await plc.wait_state({"Done", "Error"}) == "Done", \
                    await plc.read("Error")
                values = {name: await plc.read(name) for name in VARIABLES}
            assert values["Part"] == "flat" and values["Seam"] == "seam 1"
            assert values["Points"] > 50 and values["LengthMm"] > 100 and \
                not values["Partial"]
            assert values["Verdict"] in ("go", "no-go") and values["VerdictReason"]
            assert 0 < values["CoveragePct"] <= 100
            assert values["ProgramReady"] and values["ProgramFormat"] == "json"
            saved = client.get(f"/api/paths/{values['PathId']}").json()
            assert saved["seam"] == "seam 1"
            assert len(saved["document"]["points"]) == values["Points"]

        asyncio.run(job())


def test_a_fault_on_the_stage_is_an_error_until_acknowledged(tmp_path, kernels_ready):
    from asyncua import ua

    double = ua.Variant(2300.0, ua.VariantType.Double)
    with sim_plc(tmp_path / "plc", workpiece="flat") as stage:
        client, endpoint = _app(tmp_path / "app", stage_endpoint=stage.endpoint,
                                stage_security="none")
        with client:
            async def job() -> None:
                async with Plc(endpoint, "plc", "line-7") as plc:
                    await plc.call("StartJob", "flat", "seam 1", "", double)
                    await plc.wait_state({"Teaching"}, 60.0)
                    assert await asyncio.to_thread(wait_until, lambda: client.get(
                        "/api/status").json()["raw_points"] >= 20, 60.0)
                    await asyncio.to_thread(call, stage.endpoint, "InjectFault", "estop")
                    assert await plc.wait_state({"Error", "Done"}) == "Error"
                    assert "E-stop" in await plc.read("Error")
                    assert await plc.read("Partial") and await plc.read("PathId") > 0
                    assert not await plc.read("ProgramReady")
                    assert await plc.status_of("StartJob", "flat", "s", "", double) \
                        == "BadInvalidState"
                    await plc.call("Acknowledge")
                    assert await plc.read("State") == "Idle"
                    await asyncio.to_thread(call, stage.endpoint, "Reset")  # cleared
                    await plc.call("StartJob", "flat", "seam 1", "", double)
                    assert await plc.wait_state({"Done", "Error"}) == "Done", \
                        await plc.read("Error")
                    await plc.call("Reset")
                    assert await plc.read("State") == "Idle"
                    assert await plc.read("PathId") == 0

            asyncio.run(job())


def test_docs_cell_lists_every_node_and_method_of_the_server():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "cell.md").read_text()
    for name, (kind, _, _) in VARIABLES.items():
        assert f"| `{name}` | {kind} |" in text, name
    for method in ("StartJob", "Stop", "Reset", "Acknowledge"):
        assert f"| `{method}` |" in text, method
    assert NAMESPACE_URI in text
