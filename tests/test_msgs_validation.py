"""The shared validation layer (obm_msgs_py.validation) on a schema of its own (as a campaign file
package would use it): one line, full key path, allowed values, union tags left out of the path."""
from typing import Annotated, Literal, Union

import pytest
from pydantic import Field, ValidationError

from obm_msgs_py.validation import (FileFormatError, StrictModel, format_validation_error, key_paths,
                                    load_structured_text, validate)


class Grid(StrictModel):
    kind: Literal["grid"]
    values: Annotated[list[float], Field(min_length=1)]


class Random(StrictModel):
    kind: Literal["random"]
    n: Annotated[int, Field(ge=1)]


class Axis(StrictModel):
    key: str
    sweep: Annotated[Union[Grid, Random], Field(discriminator="kind")]


class Campaign(StrictModel):
    name: str
    axes: list[Axis]
    workers: Annotated[int, Field(ge=1, le=64)] = 2


class CampaignError(ValueError):
    pass


GOOD = {"name": "c", "axes": [{"key": "payload_width_mm", "sweep": {"kind": "grid", "values": [0, 5]}}]}


@pytest.mark.parametrize("data,message", [
    ({**GOOD, "workers": 0}, "campaign key 'workers' = 0 is not allowed (input should be greater than or equal to 1); "
     "allowed: an integer ≥ 1 and ≤ 64"),
    ({**GOOD, "axes": [{"key": "x", "sweep": {"kind": "random", "n": 2, "m": 1}}]},
     "campaign key 'axes[0].sweep.m' is unknown; allowed: kind, n"),
    ({**GOOD, "axes": [{"key": "x", "sweep": {"kind": "sobol"}}]},
     "campaign key 'axes[0].sweep.kind' = 'sobol' is unknown; allowed: grid, random"),
    ({**GOOD, "axes": [{"key": "x", "sweep": {"kind": "grid", "values": ["a"]}}]},
     "campaign key 'axes[0].sweep.values[0]' = 'a' is not allowed (input should be a valid number); "
     "allowed: a number"),
    ({"axes": "x", "workers": "2"}, "campaign key 'name' is missing; allowed: a string (and 2 more errors)"),
    ([], "campaign must be a mapping, got list; allowed: a mapping with keys: name, axes, workers"),
])
def test_one_line_messages(data, message):
    with pytest.raises(CampaignError) as err:
        validate(Campaign, data, "campaign", CampaignError)
    assert str(err.value) == message
    with pytest.raises(ValidationError) as raw:       # the formatter alone, on pydantic's own exception
        Campaign.model_validate(data)
    assert format_validation_error(raw.value, "campaign") == message


def test_key_paths_merge_union_members():
    assert key_paths(Campaign) == {"name", "axes", "workers"}
    assert key_paths(Axis) == {"key", "sweep", "sweep.kind", "sweep.values", "sweep.n"}


class Small(StrictModel):
    name: Literal["a", "b"]                  # one member, several tags
    size: Annotated[int, Field(ge=0)] = 0


class Large(StrictModel):
    name: Literal["c"]
    weight: Annotated[float, Field(gt=0)] | Annotated[list[float], Field(min_length=1, max_length=2)] = 1.0


class Shop(StrictModel):
    item: Annotated[Union[Small, Large], Field(discriminator="name")]


@pytest.mark.parametrize("data,message", [
    ({"item": {"name": "b", "weight": 2}}, "shop key 'item.weight' is unknown; allowed: name, size"),
    ({"item": {"name": "b", "size": -1}}, "shop key 'item.size' = -1 is not allowed (input should be greater than "
     "or equal to 0); allowed: an integer ≥ 0"),
    ({"item": {"name": "d"}}, "shop key 'item.name' = 'd' is unknown; allowed: a, b, c"),
    ({"item": {}}, "shop key 'item.name' is missing; allowed: a, b, c"),
    ({"item": 3}, "shop key 'item' = 3 is not allowed (input should be a valid dictionary or object to extract "
     "fields from); allowed: a mapping whose 'name' is one of: a, b, c"),
    ({"item": {"name": "c", "weight": [1.0, 2.0, 3.0]}}, "shop key 'item.weight' = [1.0, 2.0, 3.0] is not allowed; "
     "allowed: a number > 0 or a list of 1…2 × (a number) (and 1 more error)"),
])
def test_tags_of_a_member_and_unions_of_plain_types(data, message):
    """A Literal of several tags selects one member; a number-or-list union is one key with both forms."""
    with pytest.raises(CampaignError) as err:
        validate(Shop, data, "shop", CampaignError)
    assert str(err.value) == message


@pytest.mark.parametrize("text,fmt,message", [
    ("", "yaml", "f is empty"), ("  \n", "json", "f is empty"),
    ("a: [1,", "yaml", "f is not valid YAML: expected the node content, but found '<stream end>' (line 1, column 7)"),
    ("{", "json", "f is not valid JSON: Expecting property name enclosed in double quotes: line 1 column 2 (char 1)"),
])
def test_unparseable_text(text, fmt, message):
    with pytest.raises(FileFormatError) as err:
        load_structured_text(text, "f", fmt=fmt)
    assert str(err.value) == message
