"""CLI errors (contract: exit code 2 and a message that says what is wrong and where).

The broken configs are the repo's configs/callisto.toml with exactly one change, and the
unchanged copy is run as a control (on the in-process loopback bus, so no CAN is needed):
the error must come from that one change.
"""

import re

import pytest

from tvc_peer.sim import READY_PREFIX, run_cli

REASON_WORDS = ("type", "expected", "invalid", "float", "f64", "number", "string")


def _loop_section_edit(text: str, edit) -> str:
    m = re.search(r"^\[loop\][^\n]*\n", text, flags=re.M)
    assert m, "configs/callisto.toml has no [loop] table"
    nxt = re.search(r"^\[", text[m.end():], flags=re.M)
    end = m.end() + (nxt.start() if nxt else len(text) - m.end())
    body = edit(text[m.end():end])
    return text[:m.end()] + body + text[end:]


def _wrong_type(body: str) -> str:
    new, n = re.subn(r"^period_s\s*=.*$", 'period_s = "fast"', body, count=1, flags=re.M)
    assert n == 1, "no period_s in [loop]"
    return new


def _unknown_key(body: str) -> str:
    return "bogus_key = 1\n" + body


def _run(tvc_hil_bin, config_file, tmp_path, *extra):
    return run_cli(tvc_hil_bin, ["run", "--config", str(config_file), "--bus", "loopback",
                                 "--duration", "0.05", "--out", str(tmp_path / "out"), *extra], timeout=60)


def test_unchanged_config_copy_runs(tvc_hil_bin, config_path, tmp_path):
    good = tmp_path / "copy.toml"
    good.write_text(config_path.read_text())
    r = _run(tvc_hil_bin, good, tmp_path)
    assert r.returncode == 0, f"control run failed: exit {r.returncode}\nstdout:{r.stdout}\nstderr:{r.stderr}"


@pytest.mark.parametrize("case,edit,key,reason_words", [
    ("wrong_type", _wrong_type, "period_s", REASON_WORDS),
    ("unknown_key", _unknown_key, "bogus_key", ("unknown",)),
])
def test_malformed_config_is_rejected(tvc_hil_bin, config_path, tmp_path, case, edit, key, reason_words):
    bad = tmp_path / f"bad_{case}.toml"
    bad.write_text(_loop_section_edit(config_path.read_text(), edit))
    r = _run(tvc_hil_bin, bad, tmp_path)
    detail = f"exit {r.returncode}\nstdout: {r.stdout!r}\nstderr: {r.stderr!r}"
    assert r.returncode == 2, f"contract: malformed config -> exit code 2; got {detail}"
    assert bad.name in r.stderr, f"stderr does not name the file {bad}; {detail}"
    assert key in r.stderr, f"stderr does not name the key {key}; {detail}"
    assert any(w in r.stderr.lower() for w in reason_words), \
        f"stderr gives no reason (looked for {reason_words}); {detail}"
    assert READY_PREFIX not in r.stdout, f"simulator reported ready with a malformed config; {detail}"


def test_missing_interface_points_at_vcan_setup(tvc_hil_bin, tmp_path):
    r = run_cli(tvc_hil_bin, ["run", "--bus", "nosuchcan0", "--clock", "stepped", "--duration", "0.01",
                              "--out", str(tmp_path / "out")], timeout=60)
    detail = f"exit {r.returncode}\nstdout: {r.stdout!r}\nstderr: {r.stderr!r}"
    assert r.returncode == 2, f"contract: missing interface -> exit code 2; got {detail}"
    assert "nosuchcan0" in r.stderr, f"stderr does not name the interface; {detail}"
    assert "vcan-setup" in r.stderr, f"stderr does not point at vcan-setup/; {detail}"
    assert READY_PREFIX not in r.stdout, f"simulator reported ready without a bus; {detail}"
