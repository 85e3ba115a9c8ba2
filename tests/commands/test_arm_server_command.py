"""``vismanip arm-server``: loopback by default, refuses a client without the key, announces its ports;
``vismanip bench --link udp`` runs trials against it."""

import json
import os
import subprocess
import sys
from multiprocessing import AuthenticationError
from multiprocessing.connection import Client

import pytest

from vismanip.cli import main

pytestmark = pytest.mark.sim

KEY = "00112233445566778899aabbccddeeff"


def _server(*extra):
    env = {**os.environ, "VISMANIP_LINK_KEY": KEY}
    proc = subprocess.Popen([sys.executable, "-m", "vismanip", "arm-server", "--scenario", "standard", "--once", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    return proc, json.loads(proc.stdout.readline())


def test_the_server_binds_to_loopback_and_refuses_clients_without_the_key():
    proc, addr = _server("--sign")
    try:
        assert addr["control"][0] == "127.0.0.1" and addr["udp"][0] == "127.0.0.1"
        assert addr["signed"] and not addr["realtime"] and "key_hex" not in addr
        with pytest.raises((AuthenticationError, EOFError, ConnectionError)):
            Client(tuple(addr["control"]), authkey=b"not the key at all")
        conn = Client(tuple(addr["control"]), authkey=bytes.fromhex(KEY))  # still serving
        conn.send(("close",))
        conn.close()
        assert proc.wait(timeout=30) == 0
    finally:
        proc.kill()
        proc.stdout.close()
        proc.stderr.close()


def test_arm_server_rejects_bad_options(capsys):
    assert main(["arm-server", "--scenario", "standard", "--max-age-s", "0"]) == 2
    assert "--max-age-s: expected > 0 s" in capsys.readouterr().err


def test_bench_link_options_need_the_link(capsys):
    assert main(["bench", "standard", "--skill", "hold", "--trials", "1", "--sign"]) == 2
    assert "only with --link udp" in capsys.readouterr().err


def test_bench_over_the_link_prints_the_link_rows(tmp_path, capsys):
    out = tmp_path / "hold.json"
    assert main(["bench", "standard", "--skill", "hold", "--trials", "1", "--link", "udp", "--sign", "--quiet",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "HMAC-signed" in text and "stale commands" in text
    d = json.loads(out.read_text())
    assert d["link"]["mode"] == "lock-step" and d["link"]["links_lost"] == 0 and d["per_trial"][0]["link"]["cycles"] > 0


def test_bench_json_records_its_command_commit_and_date(tmp_path):
    out = tmp_path / "hold.json"
    assert main(["bench", "standard", "--skill", "hold", "--trials", "1", "--workers", "1", "--quiet", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["command"].startswith("vismanip ") and d["commit"] and d["date"].endswith("Z") and d["vismanip_version"]
