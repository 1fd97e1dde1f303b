"""Shared test fixtures: paths to the repository, the shared data beside it, and bundled data."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import warp as wp

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
"""The project's shared data (photometry, references); CI lays it beside the checkout."""
DATA = Path(__file__).resolve().parent / "data"

needs_cuda = pytest.mark.skipif(wp.get_cuda_device_count() == 0, reason="no CUDA device")
DEVICES = ["cpu", pytest.param("cuda", marks=[pytest.mark.cuda, needs_cuda])]
"""Parametrisation of a test over the devices: the CPU always, CUDA where there is one (``pytest -m cuda``)."""


@pytest.fixture(scope="session")
def shared() -> Path:
    """../shared, which CI provides; its absence is an error, not a skip."""
    assert SHARED.is_dir(), f"{SHARED} is missing: the tests read reference data from ../shared"
    return SHARED


def run_kido(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *args: object
             ) -> tuple[int, str, str]:
    """Run the ``kido`` console entry point in-process with ``args``: (exit status, stdout, stderr)."""
    from kido_warp.cli import main

    monkeypatch.setattr(sys, "argv", ["kido", *map(str, args)])
    with pytest.raises(SystemExit) as exited:
        main()
    captured = capsys.readouterr()
    return exited.value.code, captured.out, captured.err
