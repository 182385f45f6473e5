"""The typed event stream: the JSON form and its schema come from the Event dataclass, the
stream adds latency only to actions, sinks get every event, the doc shows the schema."""

from __future__ import annotations

import io
import json
import os
import re

import pytest

from hmi.actions.events import Event, EventKind, json_schema
from hmi.feedback.events import EventStream, describe, json_lines_sink
from hmi.vocabulary import Mode

DOC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "actions.md")


def test_an_event_round_trips_through_its_json_form():
    event = Event(EventKind.ACTION, 12.34567, gesture="nod", action="click left", latency_ms=3.14159)
    data = event.to_json()
    assert data == {"kind": "action", "t_s": 12.346, "gesture": "nod", "action": "click left",
                    "latency_ms": 3.142}
    assert json.loads(json.dumps(data)) == data
    back = Event.from_json(data)
    assert back.kind is EventKind.ACTION and back.gesture == "nod"
    mode = Event.from_json({"kind": "mode", "t_s": 1.0, "mode": "paused", "why": "pause gesture"})
    assert mode.mode is Mode.PAUSED
    with pytest.raises(ValueError, match="not an event field: colour"):
        Event.from_json({"kind": "status", "t_s": 0.0, "colour": "red"})
    with pytest.raises(ValueError):
        Event("nonsense", 0.0)


def test_the_schema_lists_every_field_and_only_the_set_ones_are_written():
    schema = json_schema()
    assert schema["required"] == ["kind", "t_s"] and schema["additionalProperties"] is False
    assert schema["properties"]["kind"]["enum"] == [k.value for k in EventKind]
    assert schema["properties"]["latency_ms"]["type"] == "number"
    assert schema["properties"]["confirmed"]["type"] == "boolean"
    for kind in EventKind:
        written = Event(kind, 0.0, why="x").to_json()
        assert set(written) <= set(schema["properties"])
        for name, value in written.items():
            want = schema["properties"][name]["type"]
            assert isinstance(value, {"string": str, "number": (int, float), "boolean": bool}[want])


def test_the_stream_times_actions_only_and_feeds_every_sink():
    now = [10.0]
    lines, seen = io.StringIO(), []
    stream = EventStream([seen.append, json_lines_sink(lines)], clock=lambda: now[0])
    stream.mark(9.996)  # the block that causes the action arrived 4 ms ago
    stream(Event(EventKind.RECOGNISED, 1.0, gesture="nod", confidence=0.91, peak_dps=80.0))
    stream(Event(EventKind.ACTION, 1.0, gesture="nod", action="click left"))
    stream.mark(float("nan"))
    stream(Event(EventKind.ACTION, 2.0, gesture="dwell", action="click left"))  # between blocks
    assert [e.latency_ms for e in seen] == [None, pytest.approx(4.0), None]
    assert stream.latencies_ms == [pytest.approx(4.0)]
    assert stream.counts["action"] == 2 and stream.counts[EventKind.RECOGNISED] == 1
    assert stream.last(EventKind.ACTION).gesture == "dwell"
    rows = [json.loads(line) for line in lines.getvalue().splitlines()]
    assert [r["kind"] for r in rows] == ["recognised", "action", "action"]
    assert rows[1]["latency_ms"] == pytest.approx(4.0)
    assert describe(seen[1]).strip() == "1.00 s  nod -> click left  [4.0 ms]"
    assert "not acted on: nod: paused" in describe(Event(EventKind.REJECTED, 3.0, gesture="nod", why="paused"))


def test_docs_show_the_generated_schema():
    text = open(DOC, encoding="utf-8").read()
    block = re.search(r"<!-- event-schema -->\n```json\n(.*?)```", text, re.S)
    assert block, "docs/actions.md lacks the event schema block"
    assert json.loads(block.group(1)) == json_schema(), \
        "docs/actions.md's event schema is stale: paste json.dumps(json_schema(), indent=2)"
