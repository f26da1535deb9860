"""The documentation site builds with no warnings, and every notebook page shows its figures."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    env = dict(os.environ, INSTHERMAL_FAST="1")
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                        str(ROOT / "docs"), str(out)], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr  # -W: any Sphinx warning fails the build
    # and nothing that reads like a Sphinx message ("file:line: WARNING: …") slipped through; the notebook
    # kernel's own logging is not one (its start-up notice, and a tornado/zmq traceback it sometimes logs
    # while shutting down — "ERROR:tornado.general:Uncaught exception in ZMQStream callback" — after the
    # notebook has run: seen once in CI)
    msgs = [x for x in r.stderr.splitlines() if re.search(r"(^|: )(WARNING|ERROR|CRITICAL): ", x)
            and "IPKernelApp" not in x]
    assert not msgs, "\n".join(msgs)
    return out


@pytest.mark.parametrize("nb", sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb")))
def test_every_notebook_page_shows_its_figures(site, nb):
    html = (site / "notebooks" / f"{nb}.html").read_text(encoding="utf-8")
    imgs = re.findall(r'<img[^>]+src="([^"]+)"', html)
    assert len(imgs) >= 2, f"{nb}: {len(imgs)} figures"
    for src in imgs:
        assert (site / "notebooks" / src).resolve().exists(), src


def test_api_and_cli_reference(site):
    # one page per module, each listed on the index
    index = (site / "api" / "index.html").read_text(encoding="utf-8")
    for mod in ("insthermal.navigate", "insthermal.model", "insthermal.tuning", "sim.scenario"):
        assert f"{mod}.html" in index, mod
    assert "insthermal.navigate.navigate" in (site / "api" / "insthermal.navigate.html").read_text(encoding="utf-8")
    assert "ThermalBiasModel" in (site / "api" / "insthermal.model.html").read_text(encoding="utf-8")
    cli = (site / "cli.html").read_text(encoding="utf-8")
    for cmd in ("fit", "compensate", "evaluate", "navigate", "compare", "simulate", "demo"):
        assert f">{cmd}<" in cli or f"insthermal {cmd}" in cli, cmd
    # options as typed: copy-paste of the page must work (no en-dash for "--", no curly quotes)
    assert "--set" in cli and "--imu" in cli
    assert "\u2013set" not in cli and "\u2013imu" not in cli and "\u201c" not in cli
    # the validation pages and the guide are on the site
    for page in ("guide", "validation/paper", "validation/consistency", "validation/recalibration",
                 "validation/crosschecks"):
        assert (site / f"{page}.html").exists(), page


def _readme_blocks():
    """The README's fenced shell blocks, each with whether it is marked illustrative (an HTML comment
    ``<!-- illustrative -->`` on the line before it)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return [(bool(m.group(1)), m.group(2)) for m in
            re.finditer(r"(<!-- illustrative -->\n)?```(?:sh|bash|shell)\n(.*?)```", text, flags=re.S)]


def test_every_readme_shell_block_runs_or_is_marked_illustrative(tmp_path):
    blocks = _readme_blocks()
    assert len(blocks) >= 2 and any(not ill for ill, _ in blocks)
    bindir = str(Path(sys.executable).parent)
    env = dict(os.environ, PATH=bindir + os.pathsep + os.environ.get("PATH", ""), MPLBACKEND="Agg")
    for ill, code in blocks:
        if ill:
            continue
        r = subprocess.run(["bash", "-euo", "pipefail", "-c", code], cwd=tmp_path, capture_output=True, text=True,
                           env=env)
        assert r.returncode == 0, f"README block failed ({r.returncode}):\n{code}\n{r.stderr[-2000:]}"
    # the tour ends at its figures and a comparison with the truth
    assert (tmp_path / "fit" / "bias_temperature.png").exists() and (tmp_path / "nav" / "solution.png").exists()
