"""pixer_cv.extras: the install command for an optional part, for a checkout and for a wheel."""
import sys
from pathlib import Path

import pytest

from pixer_cv import extras


def test_install_command_from_this_checkout():
    root = str(Path(__file__).resolve().parents[1])
    assert extras.checkout_root() == root
    assert extras.install_command("cluster") == f"{sys.executable} -m pip install -e '{root}[cluster]'"


def test_install_command_for_a_wheel(monkeypatch):
    monkeypatch.setattr(extras, "checkout_root", lambda: "")
    assert extras.install_command("viz") == f"{sys.executable} -m pip install 'pixer_cv[viz]'"


def test_needs_says_what_and_how_in_one_line(monkeypatch):
    monkeypatch.setattr(extras, "missing", lambda m: m == "ray")
    with pytest.raises(ValueError) as exc:
        extras.needs("ray", "--executor ray")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg == f"--executor ray needs ray, which is not installed: {extras.install_command('cluster')}"
    extras.needs("numpy", "anything")  # present: no error


def test_the_ray_executor_is_refused_in_one_line_when_ray_is_missing(monkeypatch, capsys):
    from pixer_cv.cli import main
    from pixer_cv.eval.executor import parse_executor

    monkeypatch.setattr(extras, "missing", lambda m: m == "ray")
    with pytest.raises(ValueError, match="--executor ray needs ray, which is not installed: .* -m pip install"):
        parse_executor("ray:auto")
    assert parse_executor("local") == ("local", None)
    assert main(["table", "sample", "--max-frames", "3", "--seeds", "1", "--variants", "baseline",
                 "--executor", "ray", "--out", "unused", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "needs ray, which is not installed" in err and "Traceback" not in err
