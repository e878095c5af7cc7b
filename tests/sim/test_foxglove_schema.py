"""Every `/idips/scene` message of a real recording validates against Foxglove's official SceneUpdate
JSON schema (the copy shipped in idipsc/_schemas/foxglove), which is also the schema the file stores."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader

from idipsc.sim.foxglove import PRIMITIVES, SCHEMA_NAME, TOPIC, scene_schema
from idipsc.sim.record import record, write_recording

ROOT = Path(__file__).resolve().parents[2]
OFFICIAL = ROOT / "idipsc" / "_schemas" / "foxglove"


def _official() -> dict[str, object]:
    schema: dict[str, object] = json.loads((OFFICIAL / "SceneUpdate.json").read_text(encoding="utf-8"))
    return schema


def _entity_schema() -> dict[str, object]:
    entities = _official()["properties"]["entities"]  # type: ignore[index]
    item: dict[str, object] = entities["items"]
    return item


def test_the_copy_is_foxgloves_official_file_with_its_license_and_origin() -> None:
    schema = _official()
    assert schema["title"] == SCHEMA_NAME and "foxglove" in str(schema["$comment"])
    # The version since Foxglove marked every property required: an entity needs all its fields.
    required = _entity_schema()["required"]
    assert isinstance(required, list) and {"lifetime", "frame_locked", "metadata", *PRIMITIVES} <= set(required)
    license_text = (OFFICIAL / "LICENSE").read_text(encoding="utf-8")
    assert license_text.startswith("MIT License") and "Foxglove Technologies" in license_text
    origin = (OFFICIAL / "README.md").read_text(encoding="utf-8")
    assert "foxglove/foxglove-sdk" in origin and "schemas/jsonschema/SceneUpdate.json" in origin
    assert "ca8a1ced73b2737d03e2e3f282b57359a1a4cb72" in origin
    # The code reads it as package data (inside the wheel as in a checkout), not from this path.
    packaged = resources.files("idipsc") / "_schemas" / "foxglove" / "SceneUpdate.json"
    assert json.loads(packaged.read_text(encoding="utf-8")) == schema == scene_schema()


@pytest.mark.parametrize("oracle", ["door", "greedy"])
def test_every_recorded_scene_message_validates_against_the_official_schema(tmp_path: Path, oracle: str) -> None:
    rec = record(oracle, 2, seed=4, humans=3, time_limit=4.0)
    path = tmp_path / "rec.mcap"
    write_recording(path, rec.examples, [e.steps for e in rec.episodes], rec.offsets)
    official = _official()
    validator = jsonschema.validators.validator_for(official)(official)
    validator.check_schema(official)
    seen = 0
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=[TOPIC]):
            assert schema is not None and schema.name == SCHEMA_NAME and schema.encoding == "jsonschema"
            assert channel.message_encoding == "json"
            assert json.loads(schema.data) == official  # the file carries the official schema itself
            body = json.loads(message.data)
            validator.validate(body)
            for entity in body["entities"]:  # the lists the old messages left out are there, if empty
                assert entity["lifetime"] == {"sec": 0, "nsec": 0}
                assert all(isinstance(entity[p], list) for p in PRIMITIVES)
                assert all("colors" in line and "indices" in line for line in entity["lines"])
            seen += 1
    assert seen == len(rec.examples) > 0


def test_a_message_without_a_required_field_is_refused() -> None:
    """The validation above has teeth: what the messages used to leave out is now an error."""
    validator = jsonschema.Draft202012Validator(_official())
    entity = {"timestamp": {"sec": 0, "nsec": 0}, "frame_id": "hallway", "id": "x", "frame_locked": False,
              "metadata": [], **{p: [] for p in PRIMITIVES}}
    assert validator.is_valid({"deletions": [], "entities": [{**entity, "lifetime": {"sec": 0, "nsec": 0}}]})
    assert not validator.is_valid({"deletions": [], "entities": [entity]})  # no lifetime
    assert not validator.is_valid({"entities": []})  # no deletions
