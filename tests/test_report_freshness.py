"""The digest that tells ``report --index`` a report is current (results/report/freshness.py):
every input byte, link target and file name counts, links are not followed, the report itself is
left out, and only a regular report file with the same digest is current."""
from __future__ import annotations

import hashlib
import re

from twitchfit.results.report.freshness import inputs_digest, is_current, stamped


def _folder(tmp_path):
    folder = tmp_path / "fit"
    folder.mkdir()
    (folder / "summary.json").write_bytes(b'{"a": 1}')
    (folder / "fit.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    return folder


def test_digest_changes_with_every_input_and_not_with_the_report(tmp_path):
    folder = _folder(tmp_path)
    digest = inputs_digest(folder, "report.html")
    assert re.fullmatch("[0-9a-f]{64}", digest)
    assert inputs_digest(folder, "report.html") == digest
    (folder / "report.html").write_text("anything", encoding="utf-8")
    assert inputs_digest(folder, "report.html") == digest
    # one byte of a figure
    data = (folder / "fit.png").read_bytes()
    (folder / "fit.png").write_bytes(data[:-1] + b"\x00")
    changed = inputs_digest(folder, "report.html")
    assert changed != digest
    (folder / "fit.png").write_bytes(data)
    assert inputs_digest(folder, "report.html") == digest
    # a renamed file, a new file
    (folder / "fit.png").rename(folder / "fit2.png")
    assert inputs_digest(folder, "report.html") not in (digest, changed)
    (folder / "fit2.png").rename(folder / "fit.png")
    (folder / "notes.txt").write_bytes(b"")
    assert inputs_digest(folder, "report.html") != digest


def test_links_count_by_their_target_and_are_not_followed(tmp_path):
    folder = _folder(tmp_path)
    outside = tmp_path / "secret.png"
    outside.write_bytes(b"one")
    (folder / "corner.png").symlink_to(outside)
    digest = inputs_digest(folder, "report.html")
    outside.write_bytes(b"two")  # the target's bytes are never read
    assert inputs_digest(folder, "report.html") == digest
    (folder / "corner.png").unlink()
    (folder / "corner.png").symlink_to(tmp_path / "other.png")
    assert inputs_digest(folder, "report.html") != digest


def test_only_a_regular_report_with_the_same_digest_is_current(tmp_path):
    folder = _folder(tmp_path)
    digest = hashlib.sha256(b"x").hexdigest()
    text = '<!DOCTYPE html>\n<html lang="en"><body>report</body></html>\n'
    report = folder / "report.html"
    assert not is_current(report, digest)  # absent
    report.write_text(stamped(text, digest), encoding="utf-8")
    assert report.read_text(encoding="utf-8") == (
        f"<!DOCTYPE html>\n<!-- twitchfit report inputs sha256:{digest} -->\n"
        '<html lang="en"><body>report</body></html>\n')
    assert is_current(report, digest)
    assert not is_current(report, hashlib.sha256(b"y").hexdigest())
    report.write_text(text, encoding="utf-8")
    assert not is_current(report, digest)  # no digest (written by write_report)
    real = tmp_path / "real.html"
    real.write_text(stamped(text, digest), encoding="utf-8")
    report.unlink()
    report.symlink_to(real)
    assert not is_current(report, digest)  # a link is never current
