"""Nothing lost through an output directory: insthermal never deletes or replaces a file it did not write."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import static_nav_csv

from insthermal.cli import main
from insthermal.fileio import atomic_write, write_columns_csv
from insthermal.outdir import OUTPUT_MARKER, check_output_dir, staged_output_dir


def _nav_csv(path, n=600, rate=10.0):
    """A static unit at 40° N, 60 s at 10 Hz, with a temperature column."""
    return static_nav_csv(path, n, rate, temp_c=25.0)


def _navigate(rec, out, *more):
    return main(["navigate", str(rec), "--init-llh", "40,116,0", "--zupt", "all", "--align-s", "20", "-o", str(out),
                 *more])


def _tree(d):
    return {os.path.relpath(os.path.join(r, f), d): open(os.path.join(r, f), "rb").read()
            for r, _, fs in os.walk(d) for f in fs}


def test_an_outdir_holding_the_input_is_refused_and_the_input_kept(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    rec = _nav_csv(out / "imu.csv")
    before = rec.read_bytes()
    assert _navigate(rec, out) == 2
    err = capsys.readouterr().err
    assert "holds the input" in err and "imu.csv" in err
    assert rec.read_bytes() == before
    # the same with the record inside a previous OUTDIR of insthermal's (it has a manifest), and as a hard link
    out2 = tmp_path / "out2"
    src = _nav_csv(tmp_path / "imu.csv")
    assert _navigate(src, out2) == 0
    os.link(src, out2 / "copy.csv")
    assert _navigate(src, out2) == 2
    assert "holds the input" in capsys.readouterr().err
    assert (out2 / "copy.csv").read_bytes() == src.read_bytes()


def test_a_users_file_added_to_an_outdir_survives_the_next_run(tmp_path, capsys):
    rec = _nav_csv(tmp_path / "imu.csv")
    out = tmp_path / "out"
    assert _navigate(rec, out) == 0
    manifest = json.loads((out / OUTPUT_MARKER).read_text())
    assert "solution.csv" in manifest["files"] and "summary.json" in manifest["files"]
    (out / "notes.txt").write_text("my notes\n")
    (out / "sub").mkdir()
    (out / "sub" / "more.txt").write_text("more\n")
    assert _navigate(rec, out) == 0
    assert (out / "notes.txt").read_text() == "my notes\n"
    assert (out / "sub" / "more.txt").read_text() == "more\n"
    assert "notes.txt" not in json.loads((out / OUTPUT_MARKER).read_text())["files"]
    # a file of ours the user edited is theirs now: the run is refused before any work, the file kept
    with open(out / "summary.json", "a") as fh:
        fh.write("\n")
    edited = (out / "summary.json").read_bytes()
    assert _navigate(rec, out) == 2
    assert "changed since insthermal wrote it" in capsys.readouterr().err
    assert (out / "summary.json").read_bytes() == edited


def test_stale_outputs_of_ours_are_removed_and_foreign_names_never_replaced(tmp_path):
    out = tmp_path / "out"
    with staged_output_dir(out) as d:
        (d / "a.txt").write_text("a1")
        (d / "b.txt").write_text("b1")
        (d / "sub").mkdir()
        (d / "sub" / "c.txt").write_text("c1")
    assert _tree(out).keys() == {"a.txt", "b.txt", "sub/c.txt", OUTPUT_MARKER}
    with staged_output_dir(out) as d:
        (d / "a.txt").write_text("a2")
    t = _tree(out)
    assert t.keys() == {"a.txt", OUTPUT_MARKER} and t["a.txt"] == b"a2"
    assert not (out / "sub").exists()
    # a name the run would write that exists and is not ours: nothing replaced, the outputs are kept aside
    (out / "b.txt").write_text("mine")
    with pytest.raises(ValueError, match="insthermal did not write"):
        with staged_output_dir(out) as d:
            (d / "a.txt").write_text("a3")
            (d / "b.txt").write_text("b3")
    assert (out / "b.txt").read_text() == "mine" and (out / "a.txt").read_text() == "a2"
    kept = [p for p in out.iterdir() if p.name.startswith("insthermal-unsaved-")]
    assert len(kept) == 1 and (kept[0] / "b.txt").read_text() == "b3"


def test_a_failed_run_leaves_the_previous_outputs_and_a_first_run_leaves_nothing(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with staged_output_dir(out) as d:
            (d / "a.txt").write_text("half")
            raise RuntimeError("disk full")
    assert not out.exists()
    with staged_output_dir(out) as d:
        (d / "a.txt").write_text("good")
    before = _tree(out)
    with pytest.raises(KeyboardInterrupt):
        with staged_output_dir(out) as d:
            (d / "a.txt").write_text("half")
            raise KeyboardInterrupt
    assert _tree(out) == before


def test_outputs_follow_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        out = tmp_path / "out"
        with staged_output_dir(out) as d:
            write_columns_csv(d / "x.csv", {"a": np.arange(3.0)})
            (d / "sub").mkdir()
            (d / "sub" / "y.txt").write_text("y")
        atomic_write(tmp_path / "m.json", lambda fh: fh.write("{}"))
    finally:
        os.umask(old)
    assert (out / "x.csv").stat().st_mode & 0o777 == 0o640
    assert (out / OUTPUT_MARKER).stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "m.json").stat().st_mode & 0o777 == 0o640
    assert out.stat().st_mode & 0o777 == 0o750
    assert (out / "sub").stat().st_mode & 0o777 == 0o750


def test_special_files_and_foreign_directories_are_refused(tmp_path):
    with pytest.raises(ValueError, match="not a regular file"):
        atomic_write("/dev/null", lambda fh: fh.write("x"))
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")
    d = tmp_path / "mine"
    d.mkdir()
    (d / "thesis.tex").write_text("x")
    with pytest.raises(ValueError, match="did not write"):
        check_output_dir(d)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / OUTPUT_MARKER).write_text(json.dumps({"format": "insthermal-manifest", "files": {"../x": [[1, 2]]}}))
    with pytest.raises(ValueError, match="outside the directory"):
        check_output_dir(bad)


def test_symbolic_links_as_outdirs(tmp_path, capsys):
    """A link to a directory holding an input is that directory (refused); a link to a previous OUTDIR is that
    OUTDIR (it runs); a dangling link is named as one — it was a bare '[Errno 17] File exists'."""
    rec = _nav_csv(tmp_path / "imu.csv")
    (tmp_path / "here").symlink_to(tmp_path)
    assert _navigate(rec, tmp_path / "here") == 2
    assert "OUTDIR holds the input" in capsys.readouterr().err
    assert _navigate(rec, tmp_path / "o") == 0
    (tmp_path / "o_link").symlink_to(tmp_path / "o")
    assert _navigate(rec, tmp_path / "o_link") == 0
    capsys.readouterr()
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere" / "x")
    assert _navigate(rec, tmp_path / "dangling") == 2
    assert "a symbolic link to" in capsys.readouterr().err and not (tmp_path / "nowhere").exists()


def test_an_output_given_as_a_link_is_written_through_it(tmp_path):
    """``-o link`` writes the link's target, as ``open`` would (before, the rename replaced the link by a regular
    file and left the target stale); a link whose target's directory does not exist is refused, nothing written."""
    target = tmp_path / "models" / "unit7.json"
    target.parent.mkdir()
    target.write_text("{}")
    link = tmp_path / "current.json"
    link.symlink_to(target)
    atomic_write(link, lambda fh: fh.write('{"new": 1}'))
    assert link.is_symlink() and json.loads(target.read_text()) == {"new": 1}
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(tmp_path / "nowhere" / "m.json")
    with pytest.raises(ValueError, match="whose directory does not exist"):
        atomic_write(dangling, lambda fh: fh.write("x"))
    assert dangling.is_symlink() and not (tmp_path / "nowhere").exists()


def test_sigterm_mid_run_leaves_nothing_behind(tmp_path):
    rec = _nav_csv(tmp_path / "imu.csv", n=36000, rate=100.0)
    out = tmp_path / "out"
    code = ("import sys, time\n"
            "import insthermal.fileio as r\n"
            "orig = r.write_columns_csv\n"
            "def slow(path, cols, **kw):\n"
            "    orig(path, cols, **kw)\n"  # the solution is written into the staging directory, then the kill
            "    open(sys.argv[1] + '.ready', 'w').close()\n"
            "    time.sleep(60)\n"
            "r.write_columns_csv = slow\n"
            "from insthermal.cli import main\n"
            "sys.exit(main(['navigate', sys.argv[2], '--init-llh', '40,116,0', '--zupt', 'all', '--align-s', '20',"
            " '-o', sys.argv[1]]))\n")
    p = subprocess.Popen([sys.executable, "-c", code, str(out), str(rec)], stderr=subprocess.PIPE)
    for _ in range(600):
        if os.path.exists(str(out) + ".ready") or p.poll() is not None:
            break
        time.sleep(0.1)
    assert p.poll() is None, p.stderr.read().decode()
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=60) == 130
    assert "interrupted" in p.stderr.read().decode()
    assert not out.exists()
