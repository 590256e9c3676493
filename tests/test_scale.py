"""Scale-out: the bench on a local Ray instance gives the local executor's leaderboard, and a Ray
address that does not answer is a clear error within seconds."""

import json
import socket
import time

import pytest

from ikgym.benchmarks.cli import main
from ikgym.benchmarks.executors import make_executor, probe

pytest.importorskip("ray")

ARGS = ["bench", "--quick", "--robot", "planar3r", "--methods", "pinv,ej-ritz", "--workers", "2"]


def _rows(out):
    rows = json.loads((out / "leaderboard.json").read_text())["rows"]
    return {r["method"]: {k: v for k, v in r.items() if k != "seconds"} for r in rows}


def test_ray_bench_gives_the_local_leaderboard(tmp_path):
    t0 = time.perf_counter()
    assert main([*ARGS, "--out", str(tmp_path / "local")]) == 0
    t1 = time.perf_counter()
    assert main([*ARGS, "--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    t2 = time.perf_counter()
    local, ray = _rows(tmp_path / "local"), _rows(tmp_path / "ray")
    assert set(local) == {"pinv", "ej-ritz"}
    assert local == ray  # the deterministic methods: every figure identical
    meta = json.loads((tmp_path / "ray" / "leaderboard.json").read_text())["meta"]
    assert meta["executor"] == "ray"
    print(f"local {t1 - t0:.1f} s, ray {t2 - t1:.1f} s")


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # nothing listens there once closed


def test_a_ray_address_that_does_not_answer_fails_fast(tmp_path, capsys):
    address = f"127.0.0.1:{_closed_port()}"
    t0 = time.perf_counter()
    code = main([*ARGS, "--out", str(tmp_path), "--executor", "ray", "--address", address])
    assert time.perf_counter() - t0 < 15
    assert code == 2
    err = capsys.readouterr().err
    assert address in err and "does not answer" in err and "ray start --head" in err
    assert not (tmp_path / "leaderboard.json").exists()


def test_bad_executor_arguments():
    with pytest.raises(ValueError, match="host:port"):
        probe("nonsense")
    with pytest.raises(ValueError, match="unknown executor"):
        make_executor("dask")
    with pytest.raises(ValueError, match="--executor ray only"):
        make_executor("local", address="auto")


def test_auto_pointing_at_a_stopped_cluster_fails_fast(tmp_path, monkeypatch, capsys):
    """A cluster file or $RAY_ADDRESS left by a head that has stopped: no minutes of retries."""
    monkeypatch.setenv("RAY_ADDRESS", f"127.0.0.1:{_closed_port()}")
    t0 = time.perf_counter()
    code = main([*ARGS, "--out", str(tmp_path), "--executor", "ray", "--address", "auto"])
    assert code == 2 and time.perf_counter() - t0 < 15
    assert "'auto' (= 127.0.0.1:" in capsys.readouterr().err


@pytest.mark.parametrize("reply", [b"", b"HTTP/1.1 200 OK\r\nContent-Length: 0\r\n\r\n",
                                   b"SSH-2.0-OpenSSH_9.2\r\n"])
def test_an_address_that_answers_tcp_but_is_not_ray_is_one_line_fast(tmp_path, capsys, reply):
    """A TCP server that is not Ray (silent, HTTP/1, SSH) passed the probe and hung > 200 s."""
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)
    port = server.getsockname()[1]
    done = threading.Event()

    def serve():
        server.settimeout(0.5)
        while not done.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            if reply:
                conn.sendall(reply)
            done.wait(20)
            conn.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        t0 = time.perf_counter()
        code = main([*ARGS, "--out", str(tmp_path), "--executor", "ray", "--address",
                     f"127.0.0.1:{port}"])
        assert code == 2 and time.perf_counter() - t0 < 15
        err = capsys.readouterr().err
        assert "answers, but not as Ray" in err and len(err.strip().splitlines()) == 1
    finally:
        done.set()
        thread.join(5)
        server.close()
    assert not (tmp_path / "leaderboard.json").exists()
