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
    api = (site / "api.html").read_text(encoding="utf-8")
    assert "insthermal.navigate.navigate" in api and "ThermalBiasModel" in api
    cli = (site / "cli.html").read_text(encoding="utf-8")
    for cmd in ("fit", "compensate", "evaluate", "navigate", "compare", "simulate", "demo"):
        assert f">{cmd}<" in cli or f"insthermal {cmd}" in cli, cmd
