"""docs/spec.md is generated from the key table the spec reader uses, and is current.

The reader's accepted keys come from :data:`twitchfit.inputs.spec_schema.SPEC_KEYS`; these tests
check the committed reference equals the generated text, that every key the reader accepts is
documented and every documented key is accepted (shown by the reader's own error listing), and that
the annotated example in :mod:`twitchfit.inputs.spec`'s docstring names only keys of the table.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

import twitchfit.inputs.spec as spec_module
from twitchfit.errors import SpecError
from twitchfit.inputs.spec import load_spec
from twitchfit.inputs.spec_reference import spec_reference
from twitchfit.inputs.spec_schema import SECTIONS, SPEC_KEYS, section_keys

ROOT = Path(__file__).resolve().parents[1]
FROG = ROOT / "fits" / "frog_tibialis_10C.toml"


def test_committed_reference_is_current():
    committed = (ROOT / "docs" / "spec.md").read_text(encoding="utf-8")
    assert committed == spec_reference(), (
        "docs/spec.md is stale: python -m twitchfit.inputs.spec_reference > docs/spec.md")


def test_every_key_is_documented_under_its_section():
    text = spec_reference()
    for section, heading in SECTIONS.items():
        part = text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]
        documented = re.findall(r"^\| `([a-z0-9_]+)` \|", part.split("\nParameters of")[0],
                                flags=re.M)
        assert tuple(documented) == section_keys(section), section
    for required in ("stimulus_time", "window", "downsample", "noise", "noise_order", "normalise",
                     "## [condition]"):
        assert required in text


@pytest.mark.parametrize("table, where", [("mcmc", "[mcmc]"), ("least_squares", "[least_squares]"),
                                           ("condition", "[condition]")])
def test_the_reader_accepts_exactly_the_documented_keys(tmp_path, table, where):
    """An unknown key's error lists the allowed keys: they are the table's, in its order."""
    text = FROG.read_text(encoding="utf-8")
    marker = f"\n{where}\n"
    text = text.replace(marker, f"{marker}bogus_key = 1\n") if marker in text else (
        text + f"\n{where}\nbogus_key = 1\n")
    path = tmp_path / "spec.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SpecError) as error:
        load_spec(path)
    assert f"allowed keys: {', '.join(section_keys(table))}" in str(error.value)


def test_docstring_example_names_only_table_keys():
    sections = {"": "", "condition": "condition", "targets": None, "constraints": "constraints",
                "mechanics": "mechanics", "least_squares": "least_squares", "mcmc": "mcmc",
                "temperature": "temperature", "pooling": "pooling"}
    known = {entry.key for entry in SPEC_KEYS}
    current, seen = "", set()
    for line in spec_module.__doc__.split("Parameters (")[0].splitlines():
        header = re.match(r"\s+\[\[?([a-z_.0-9]+)\]\]?", line)
        if header:
            name = header.group(1)
            current = "parameters.NAME" if name.startswith("parameters.") else sections[name]
            continue
        match = re.match(r"\s{4}([a-z_0-9]+) = ", line)
        if match:
            key = match.group(1)
            seen.add(key)
            if current is None:
                assert key in section_keys("targets.features") + section_keys("targets.trace")
            else:
                assert key in section_keys(current), (current, key)
    assert len(seen) > 40 and seen <= known
