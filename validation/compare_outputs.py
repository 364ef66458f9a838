"""Run every spec in fits/ and diff the outputs of two twitchfit versions.

Used to check that a refactoring changes only what it means to change::

    # with the old version installed
    python validation/compare_outputs.py run /tmp/before
    # with the new version installed
    python validation/compare_outputs.py run /tmp/after
    python validation/compare_outputs.py diff /tmp/before /tmp/after

``run`` fits every ``fits/*.toml`` with the installed twitchfit (``python -m twitchfit``, two jobs)
and writes the reports. ``diff`` compares ``summary.json`` key by key (timings dropped) and the text
of ``report.html`` (embedded images and timing lines dropped), and prints every difference.
"""
from __future__ import annotations

import argparse
import difflib
import json
import math
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Keys whose values are wall-clock times or depend on where and when the run happened.
VOLATILE = re.compile(r"(^|\.)(timings|created_at|spec_path|wall_s)(\.|$)|_s$")


def run(out: Path) -> None:
    """Fit every shipped spec into ``out`` and write the reports and the index."""
    specs = sorted(str(path) for path in (ROOT / "fits").glob("*.toml"))
    command = [sys.executable, "-m", "twitchfit", "fit", *specs, "--out", str(out), "--jobs", "2"]
    subprocess.run(command, check=False)
    subprocess.run([sys.executable, "-m", "twitchfit", "report", "--index", str(out)], check=True)


def flatten(value, prefix: str = "") -> dict:
    """Nested JSON as ``{dotted.key: leaf}``."""
    if isinstance(value, dict):
        out = {}
        for key, item in value.items():
            out.update(flatten(item, f"{prefix}.{key}" if prefix else str(key)))
        return out
    if isinstance(value, list):
        out = {}
        for index, item in enumerate(value):
            out.update(flatten(item, f"{prefix}[{index}]"))
        return out or {prefix: []}
    return {prefix: value}


def checkout_relative(value):
    """A path inside a checkout as the part from ``fits/`` or ``data/`` on (the two runs may be made
    from different clones)."""
    if isinstance(value, str):
        match = re.search(r"/(fits|data)/[^/]+$", value)
        if match:
            return value[match.start() + 1:]
    return value


def same(a, b) -> bool:
    """Equal leaves; floats equal to 1e-12 relative (JSON round trips keep every digit)."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isfinite(a) and math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300))
    return a == b


def report_text(path: Path) -> list[str]:
    """The report's lines without embedded images and timing figures."""
    text = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "IMAGE", path.read_text())
    text = re.sub(r">\s*<", ">\n<", text)
    text = re.sub(r"/[^<>\s]*/(fits|data)/", r"\1/", text)  # checkout paths: the two runs' clones
    return [line for line in text.splitlines() if not re.search(r"seconds|timings|_s<", line)]


def diff(before: Path, after: Path) -> int:
    """Print every difference between the result folders under ``before`` and ``after``."""
    names = sorted({p.parent.name for p in before.glob("*/summary.json")}
                   | {p.parent.name for p in after.glob("*/summary.json")})
    changed = 0
    key_changes: dict[str, set] = {"removed": set(), "added": set()}
    for name in names:
        old_file, new_file = before / name / "summary.json", after / name / "summary.json"
        if not (old_file.exists() and new_file.exists()):
            print(f"{name}: only in {'before' if old_file.exists() else 'after'}")
            changed += 1
            continue
        old, new = (
            {k: checkout_relative(v) for k, v in flatten(json.loads(path.read_text())).items()
             if not VOLATILE.search(k)} for path in (old_file, new_file))
        removed = sorted(set(old) - set(new))
        added = sorted(set(new) - set(old))
        key_changes["removed"].update(re.sub(r"\[\d+\]", "[i]", k) for k in removed)
        key_changes["added"].update(re.sub(r"\[\d+\]", "[i]", k) for k in added)
        values = [k for k in sorted(set(old) & set(new)) if not same(old[k], new[k])]
        for key in values:
            print(f"{name}: summary {key}: {old[key]!r} -> {new[key]!r}")
        lines = list(difflib.unified_diff(report_text(before / name / "report.html"),
                                          report_text(after / name / "report.html"), lineterm="",
                                          n=0))
        report_lines = [line for line in lines if line[:1] in "+-"
                        and line[:3] not in ("+++", "---")]
        for line in report_lines:
            print(f"{name}: report {line[:200]}")
        changed += bool(values or report_lines)
    for kind, keys in key_changes.items():
        for key in sorted(keys):
            print(f"summary key {kind} (some fits): {key}")
    print(f"{len(names)} fits compared, {changed} with value or report differences")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("run").add_argument("out", type=Path)
    compare = sub.add_parser("diff")
    compare.add_argument("before", type=Path)
    compare.add_argument("after", type=Path)
    args = parser.parse_args(argv)
    if args.command == "run":
        run(args.out)
        return 0
    return diff(args.before, args.after)


if __name__ == "__main__":
    sys.exit(main())
