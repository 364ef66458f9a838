"""The spec reference ``docs/spec.md``, made from the key table the reader uses.

``python -m twitchfit.inputs.spec_reference > docs/spec.md`` regenerates it; a test checks that the
committed file equals :func:`spec_reference`'s text. Every key comes from
:data:`twitchfit.inputs.spec_schema.SPEC_KEYS` (the keys :func:`twitchfit.inputs.spec.load_spec`
accepts), the ``[least_squares]`` and ``[mcmc]`` defaults from their settings classes, and the
parameter names and units from the models themselves, so the reference cannot drift from the code.
"""
from __future__ import annotations

import dataclasses

from ..model.registry import get_model, model_names
from .spec_schema import SECTIONS, SPEC_KEYS
from .spec_types import LeastSquaresSettings, McmcSettings, parameter_vocabulary

_INTRO = """# Fit spec reference

A fit spec is one TOML file per fit (`fits/*.toml` are examples). `twitchfit init` writes a
commented one from a recording or twitch times; `twitchfit fit SPEC.toml --out results` fits it.
Time is in ms and rates in 1/ms throughout. Unknown keys, wrong types and missing required keys are
errors naming the file, the key and the value. The rules across keys are in the docstring of
`twitchfit.inputs.spec`.

This file is generated from the key table the reader uses (`twitchfit.inputs.spec_schema`);
regenerate it with `python -m twitchfit.inputs.spec_reference > docs/spec.md`.
"""


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def _defaults(section: str) -> dict:
    settings = {"least_squares": LeastSquaresSettings, "mcmc": McmcSettings}.get(section)
    if settings is None:
        return {}
    values = {field.name: getattr(settings(), field.name) for field in
              dataclasses.fields(settings)}
    return {name: str(value).lower() if isinstance(value, bool) else repr(value)
            for name, value in values.items()}


def _parameters() -> list[str]:
    lines = []
    for name in model_names():
        model = get_model(name)
        lines += ["", f"Parameters of model `{name}` (`[parameters.NAME]`; the model's, then the "
                  "nuisance parameters):", "", "| parameter | unit | meaning |", "|---|---|---|"]
        for parameter, info in parameter_vocabulary(model).items():
            lines.append(f"| `{parameter}` | {_cell(info.unit)} | {_cell(info.meaning)} |")
    return lines


def spec_reference() -> str:
    """The text of ``docs/spec.md`` (Markdown)."""
    order = get_model(model_names()[0]).default_order
    fill = {"order": "[" + ", ".join(f'"{name}"' for name in order) + "]",
            "inequality": " >= ".join(order)}
    lines = [_INTRO]
    for section, heading in SECTIONS.items():
        defaults = _defaults(section)
        lines += [f"## {heading}", "", "| key | type | unit | default | meaning |",
                  "|---|---|---|---|---|"]
        for entry in SPEC_KEYS:
            if entry.section != section:
                continue
            default = defaults.get(entry.key, entry.default)
            meaning = entry.meaning
            for name, text in fill.items():
                meaning = meaning.replace("{" + name + "}", text)
            lines.append(f"| `{entry.key}` | {_cell(entry.type)} | {_cell(entry.unit)} | "
                         f"{_cell(default)} | {_cell(meaning)} |")
        if section == "parameters.NAME":
            lines += _parameters()
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(spec_reference(), end="")
