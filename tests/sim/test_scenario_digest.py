"""``scenario_sha256`` covers the files a scenario references (an audit ran one scenario
on two versions of a recording: same digest, minimum separations 3.44 and 2.62 m)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from uascollab.scenario import load_embedded, scenario_to_document
from uascollab.sim.loop import scenario_sha256


def test_a_file_less_scenario_hashes_its_document_alone() -> None:
    s = load_embedded("paper")
    doc = json.dumps(scenario_to_document(s), sort_keys=True, separators=(",", ":"))
    assert scenario_sha256(s) == hashlib.sha256(doc.encode()).hexdigest()


def test_an_edited_recording_changes_the_digest(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    source = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "pedestrians"
    source = source / "crowds_zara01.txt"
    if not source.is_file():
        pytest.skip(f"{source} not found")
    digests = []
    for name, edit in (("a", False), ("b", True)):
        folder = tmp_path / name
        folder.mkdir()
        data = source.read_bytes()
        if edit:  # the last sample of the file moved by a millimetre
            head, last = data.rstrip(b"\n").rsplit(b"\n", 1)
            parts = last.split()
            parts[-1] = f"{float(parts[-1]) + 0.001:.4f}".encode()
            data = head + b"\n" + b"\t".join(parts) + b"\n"
        (folder / "crowds_zara01.txt").write_bytes(data)
        monkeypatch.setenv("UASCOLLAB_PEDESTRIANS", str(folder))
        s = load_embedded("paper-recorded")
        digests.append(scenario_sha256(s))
        files = [hashlib.sha256(data).hexdigest()]
        doc = {"scenario": scenario_to_document(s), "file_sha256": files}
        text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
        assert digests[-1] == hashlib.sha256(text.encode()).hexdigest()
    assert digests[0] != digests[1]
