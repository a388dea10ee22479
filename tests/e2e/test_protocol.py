"""The editor refuses a server that speaks another protocol version than the page."""

from __future__ import annotations

import json

from app.routers.schemas import PROTOCOL_VERSION

LONG = 60_000  # ms


def test_a_server_speaking_another_protocol_gets_a_banner_and_no_program(page, server):
    catalog = server.api("GET", "api/catalog")
    other = PROTOCOL_VERSION + 1
    page.route("**/api/catalog", lambda route: route.fulfill(
        status=200, content_type="application/json",
        body=json.dumps({**catalog, "protocol": other})))
    sent: list[str] = []
    page.on("request", lambda r: sent.append(f"{r.method} {r.url}") if r.method != "GET" else None)
    page.goto(server.url + "?view3d=0")
    banner = page.wait_for_selector("[data-testid=protocol-banner]", timeout=LONG)
    assert banner.inner_text() == (
        f"server speaks protocol {other}, this page speaks {PROTOCOL_VERSION}; reload")
    # Neither compile-as-you-edit (300 ms after a change), Save nor Run sends the program.
    page.click("[data-testid=save]")
    page.click("[data-testid=run]")
    page.wait_for_timeout(1500)
    assert sent == []
    assert page.locator("[data-testid=protocol-banner]").is_visible()


def test_a_server_speaking_the_same_protocol_gets_the_program(page, server):
    sent: list[str] = []
    page.on("request", lambda r: sent.append(f"{r.method} {r.url.split('?')[0]}"))
    page.goto(server.url + "?view3d=0")
    page.wait_for_selector("[data-testid=palette-Wait]", timeout=LONG)
    # The server's default program has opened (a name typed before it has would be replaced
    # by its own), and compiled.
    default = server.api("GET", "api/programs")["default"]
    page.wait_for_function(
        "n => document.querySelector('[data-testid=program-name]').value === n", arg=default,
        timeout=LONG)
    page.wait_for_selector("[data-testid=compile-state]:text('ok')", timeout=LONG)
    page.fill("[data-testid=program-name]", "same_protocol")
    page.click("[data-testid=save]")
    page.wait_for_selector("[data-testid=message]:has-text('saved same_protocol')", timeout=LONG)
    assert page.locator("[data-testid=protocol-banner]").count() == 0
    assert f"POST {server.url}api/compile" in sent
    assert f"PUT {server.url}api/programs/same_protocol" in sent
