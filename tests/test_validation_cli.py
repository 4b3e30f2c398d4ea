"""Issue 11, item 5: the CLI rejects bad arguments with exit status 2 and one line, before any
work, and metrics.json keeps non-finite values."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import types

import pytest

from hddlib import reproduce as rp
from hddlib.__main__ import main

RAN = []


def _fake_part(monkeypatch, value=2.0):
    mod = types.ModuleType("hddlib_fake_part")

    def reproduce(out_dir):
        RAN.append(out_dir)
        return rp.PartResult([], {"gain": rp.Metric(value, paper=2.5, unit="dB", note="t"),
                                  "up": rp.Metric(math.inf), "down": rp.Metric(-math.inf),
                                  "undef": rp.Metric(math.nan, paper=math.inf)})

    mod.reproduce = reproduce
    monkeypatch.setitem(sys.modules, "hddlib_fake_part", mod)
    monkeypatch.setattr(rp, "PARTS", {"fake": "hddlib_fake_part"})
    monkeypatch.setattr(rp, "available_parts", lambda: ["fake"])
    monkeypatch.setattr("hddlib.__main__.PARTS", rp.PARTS)
    monkeypatch.setattr("hddlib.__main__.available_parts", rp.available_parts)
    RAN.clear()


def _one_line_error(capsys):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err, err
    return err


def test_all_with_unknown_part_is_rejected_not_ignored():
    r = subprocess.run([sys.executable, "-m", "hddlib", "reproduce", "all", "nosuchpart"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "nosuchpart" in r.stderr and r.stderr.count("\n") == 1
    assert r.stdout == ""


@pytest.mark.parametrize("argv", [["reproduce", "fake", "nosuchpart"], ["reproduce", "all", "x"],
                                  ["reproduce", "--bogus"], ["reproduce", "--out"], [],
                                  ["frobnicate"], ["reproduce", "--out", ""]])
def test_bad_arguments_exit_2_with_one_line_before_work(monkeypatch, capsys, argv):
    _fake_part(monkeypatch)
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    assert rc == 2
    _one_line_error(capsys)
    assert RAN == []


def test_out_is_an_existing_file(monkeypatch, capsys, tmp_path):
    _fake_part(monkeypatch)
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["reproduce", "fake", "--out", str(f)]) == 2
    assert "not a directory" in _one_line_error(capsys)
    assert RAN == []


def test_out_unwritable(monkeypatch, capsys, tmp_path):
    _fake_part(monkeypatch)
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["reproduce", "fake", "--out", str(f / "sub")]) == 2  # parent is a file
    assert "not a writable directory" in _one_line_error(capsys)
    assert main(["reproduce", "fake", "--out", "/proc/hddlib-no/such"]) == 2
    _one_line_error(capsys)
    assert RAN == []


@pytest.mark.parametrize("content", ["{not json", "[1, 2]", '{"fake": 3}',
                                     '{"fake": {"figures": [], "seconds": 1, "metrics": {"a": {"value": "big",'
                                     ' "paper": null, "unit": "", "note": ""}}}}',
                                     '{"fake": {"figures": "x", "seconds": 1, "metrics": {}}}'])
def test_malformed_metrics_json_detected_up_front(monkeypatch, capsys, tmp_path, content):
    _fake_part(monkeypatch)
    (tmp_path / "metrics.json").write_text(content)
    assert main(["reproduce", "fake", "--out", str(tmp_path)]) == 2
    assert "malformed" in _one_line_error(capsys)
    assert RAN == []
    with pytest.raises(ValueError, match="malformed"):
        rp.run(["fake"], tmp_path)
    assert RAN == []


def test_run_rejects_all_plus_unknown(monkeypatch, tmp_path):
    _fake_part(monkeypatch)
    with pytest.raises(ValueError, match="unknown part 'zzz'"):
        rp.run(["all", "zzz"], tmp_path)
    with pytest.raises(ValueError, match="names"):
        rp.run([3], tmp_path)
    assert RAN == []


def test_nonfinite_metrics_written_explicitly_and_read_back(monkeypatch, tmp_path, capsys):
    _fake_part(monkeypatch)
    assert main(["reproduce", "fake", "--out", str(tmp_path)]) == 0
    raw = json.loads((tmp_path / "metrics.json").read_text())
    m = raw["fake"]["metrics"]
    assert m["up"]["value"] == "inf" and m["down"]["value"] == "-inf"
    assert m["undef"]["value"] == "nan" and m["undef"]["paper"] == "inf"
    assert m["gain"]["value"] == 2.0 and m["up"]["paper"] is None
    back = rp.read_metrics(tmp_path / "metrics.json")["fake"]["metrics"]
    assert back["up"]["value"] == math.inf and back["down"]["value"] == -math.inf
    assert math.isnan(back["undef"]["value"]) and back["undef"]["paper"] == math.inf
    out = capsys.readouterr().out
    assert "inf" in out and "nan" in out
    # a second run keeps the file readable (it is re-read up front)
    assert main(["reproduce", "fake", "--out", str(tmp_path)]) == 0
    assert len(RAN) == 2


def test_encode_decode_round_trip_and_rejects_garbage():
    for v in (0.0, -1.5, 1e300, math.inf, -math.inf):
        assert rp.decode_number(rp.encode_number(v)) == v
    assert math.isnan(rp.decode_number(rp.encode_number(math.nan)))
    for bad in ("Infinity", "1.0", True, [1], {}):
        with pytest.raises(ValueError):
            rp.decode_number(bad)
