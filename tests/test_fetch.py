"""``quarc tasks fetch quarc-v1`` and the task source ``quarc-v1``: downloads from a loopback
server (good files, a corrupted one, a missing one, none reachable), copies from a clone, and
the source read through ``$QUARC_DATA_DIR``. Never the network."""

from __future__ import annotations

import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from quarc.apps.cli import main
from quarc.errors import TaskSourceError
from quarc.suites import load_tasks
from quarc.tasks.fetched import QUARC_V1, sha256

NAMES = sorted(QUARC_V1.files)


@pytest.fixture
def data_dir(tmp_path, monkeypatch):
    d = tmp_path / "data"
    monkeypatch.setenv("QUARC_DATA_DIR", str(d))
    monkeypatch.delenv("QUARC_FETCH_BASE_URL", raising=False)
    return d


class _Files:
    """A loopback HTTP server answering ``GET /<name>`` from a dict (404 otherwise)."""

    def __init__(self, files: dict[str, bytes]):
        self.files, self.requests = files, []
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):
                outer.requests.append(self.path)
                body = outer.files.get(self.path.rsplit("/", 1)[-1])
                if body is None:
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *a):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/final_task"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(5)


def _originals(v1_path) -> dict[str, bytes]:
    return {n: (v1_path / n).read_bytes() for n in NAMES}


def _fetch(*argv) -> int:
    return main(["tasks", "fetch", "quarc-v1", *argv])


def _one_line(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, lines
    return lines[0]


def test_the_recorded_digests_are_those_of_the_reference_copy(v1_path):
    assert {n: sha256(b) for n, b in _originals(v1_path).items()} == QUARC_V1.files
    assert len(QUARC_V1.commit) == 40 and QUARC_V1.commit.startswith("a952f48")
    assert QUARC_V1.raw_base == ("https://raw.githubusercontent.com/HCIS-Lab/Affordance-Guided-Self-Consistent-MLLM/"
                                 f"{QUARC_V1.commit}/src/config/final_task")


def test_fetch_from_a_loopback_server_then_read_by_name(v1_path, data_dir, capsys):
    with _Files(_originals(v1_path)) as srv:
        assert _fetch("--base-url", srv.url) == 0
        assert sorted(srv.requests) == [f"/final_task/{n}" for n in NAMES]
        folder = data_dir / "quarc-v1"
        assert sorted(p.name for p in folder.iterdir()) == NAMES  # no temporary file left
        assert all((folder / n).read_bytes() == (v1_path / n).read_bytes() for n in NAMES)
        assert _fetch("--base-url", srv.url) == 0  # already there and checked: nothing downloaded
        assert len(srv.requests) == len(NAMES)
    ts, ref = load_tasks("quarc-v1"), load_tasks(v1_path)
    assert ts.source == "suite:quarc-v1" and ts.version == QUARC_V1.commit
    assert [t.id for t in ts.tasks] == [t.id for t in ref.tasks] and len(ts.tasks) == 149
    assert [t.answer for t in ts.tasks] == [t.answer for t in ref.tasks]
    assert [i.id for i in ts.invalid] == ["general_easy/3"]
    assert main(["tasks", "list", "--tasks", "quarc-v1"]) == 0
    assert "149 tasks from suite:quarc-v1, 1 invalid" in capsys.readouterr().out


def test_the_base_url_may_come_from_the_environment(v1_path, data_dir, monkeypatch):
    with _Files(_originals(v1_path)) as srv:
        monkeypatch.setenv("QUARC_FETCH_BASE_URL", srv.url)
        assert _fetch() == 0 and len(srv.requests) == len(NAMES)


def test_a_corrupted_file_is_refused_and_nothing_is_written(v1_path, data_dir, capsys):
    files = _originals(v1_path)
    files["obstacles.yaml"] = files["obstacles.yaml"].replace(b"0.", b"1.", 1)
    with _Files(files) as srv:
        assert _fetch("--base-url", srv.url) == 2
    line = _one_line(capsys.readouterr().err)
    assert "refused" in line and "obstacles.yaml" in line and "SHA-256" in line
    folder = data_dir / "quarc-v1"
    assert not folder.exists() or list(folder.iterdir()) == []  # not even the four good ones
    with pytest.raises(TaskSourceError, match="quarc tasks fetch quarc-v1"):
        load_tasks("quarc-v1")


def test_a_missing_file_is_one_line_and_nothing_is_written(v1_path, data_dir, capsys):
    files = _originals(v1_path)
    del files["distance.yaml"]
    with _Files(files) as srv:
        assert _fetch("--base-url", srv.url) == 2
    line = _one_line(capsys.readouterr().err)
    assert "HTTP 404" in line and "distance.yaml" in line
    assert not (data_dir / "quarc-v1").exists() or list((data_dir / "quarc-v1").iterdir()) == []


def test_an_unreachable_server_is_one_line(data_dir, capsys):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    assert _fetch("--base-url", f"http://127.0.0.1:{port}/x", "--timeout", "5") == 2
    line = _one_line(capsys.readouterr().err)
    assert "cannot reach 127.0.0.1" in line and "--from" in line
    assert not (data_dir / "quarc-v1").exists()


def test_only_https_except_a_loopback_server(data_dir, capsys):
    assert _fetch("--base-url", "http://example.com/final_task") == 2
    assert "https://" in _one_line(capsys.readouterr().err)
    assert _fetch("--base-url", "file:///etc") == 2
    capsys.readouterr()


def test_from_the_reference_copy_and_from_a_clone(v1_path, data_dir, tmp_path, capsys):
    assert _fetch("--from", str(v1_path)) == 0
    assert sorted(p.name for p in (data_dir / "quarc-v1").iterdir()) == NAMES
    assert len(load_tasks("quarc-v1").tasks) == 149
    for p in (data_dir / "quarc-v1").iterdir():
        p.unlink()
    clone = tmp_path / "clone"
    final = clone / QUARC_V1.folder
    final.mkdir(parents=True)
    for n, b in _originals(v1_path).items():
        (final / n).write_bytes(b)
    (final / "all.yaml").write_text("not one of the five\n")  # the clone's other files are not taken
    assert _fetch("--from", str(clone)) == 0
    assert sorted(p.name for p in (data_dir / "quarc-v1").iterdir()) == NAMES
    capsys.readouterr()


def test_from_a_clone_at_another_commit_is_refused(v1_path, data_dir, tmp_path, capsys):
    clone = tmp_path / "final_task"
    clone.mkdir()
    for n, b in _originals(v1_path).items():
        (clone / n).write_bytes(b)
    (clone / "general_easy.yaml").write_bytes(b"# edited\n" + (v1_path / "general_easy.yaml").read_bytes())
    assert _fetch("--from", str(clone)) == 2
    line = _one_line(capsys.readouterr().err)
    assert "general_easy.yaml" in line and "a952f48" in line
    assert not (data_dir / "quarc-v1").exists()
    (clone / "distance.yaml").unlink()
    assert _fetch("--from", str(clone)) == 2
    assert "lacks distance.yaml" in _one_line(capsys.readouterr().err)
    assert _fetch("--from", str(tmp_path / "nowhere")) == 2
    assert "no such folder" in _one_line(capsys.readouterr().err)


def test_the_source_name_says_how_to_fetch_and_checks_what_it_reads(v1_path, data_dir, capsys):
    with pytest.raises(TaskSourceError, match=r"run 'quarc tasks fetch quarc-v1'"):
        load_tasks("quarc-v1")
    for argv in (["tasks", "list", "--tasks", "quarc-v1"], ["replay", "--tasks", "quarc-v1", "--sim", "symbolic"],
                 ["eval", "--tasks", "quarc-v1", "--planner", "oracle", "--sim", "symbolic", "--out",
                  str(data_dir.parent / "run")]):
        assert main(argv) == 2, argv
        assert "quarc tasks fetch quarc-v1" in _one_line(capsys.readouterr().err)
    assert _fetch("--from", str(v1_path)) == 0
    cached = data_dir / "quarc-v1" / "distance.yaml"
    cached.write_bytes(cached.read_bytes() + b"\n# changed\n")
    with pytest.raises(TaskSourceError, match="distance.yaml is not the file of"):
        load_tasks("quarc-v1")
    assert _fetch("--from", str(v1_path)) == 0  # fetched again: the changed file is replaced
    assert cached.read_bytes() == (v1_path / "distance.yaml").read_bytes()
    capsys.readouterr()


def test_the_gym_env_takes_the_name(v1_path, data_dir, capsys):
    pytest.importorskip("gymnasium")
    from quarc.errors import QuarcError
    from quarc.gym import QuarcEnv

    with pytest.raises(QuarcError, match="quarc tasks fetch quarc-v1"):
        QuarcEnv(tasks="quarc-v1")
    assert _fetch("--from", str(v1_path)) == 0
    env = QuarcEnv(tasks="quarc-v1", sim="symbolic")
    env.reset(seed=0, options={"task": "obstacles/19"})
    assert env.task.id == "obstacles/19" and env.task.source.endswith("obstacles.yaml")
    env.close()
    capsys.readouterr()


def test_unknown_release_name(data_dir, capsys):
    assert main(["tasks", "fetch", "quarc-v2"]) == 2
    assert "did you mean 'quarc-v1'" in _one_line(capsys.readouterr().err)
