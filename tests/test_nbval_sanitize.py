"""The nbval sanitisers (nbval_sanitize.cfg) mask what varies between runs, and nothing else."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from nbval.plugin import get_sanitize_patterns

CFG = Path(__file__).resolve().parents[1] / "nbval_sanitize.cfg"


def sanitize(text: str) -> str:
    patterns = dict(get_sanitize_patterns(CFG.read_text(encoding="ascii")))
    for regex, replace in patterns.items():
        text = re.sub(regex, replace, text)
    return text


def test_config_parses():
    pairs = get_sanitize_patterns(CFG.read_text(encoding="ascii"))
    assert len(pairs) >= 8
    for regex, replace in pairs:
        re.compile(regex)
        assert regex == regex.strip() and replace == replace.strip(), (regex, replace)


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            "<fdi_repro.detect.pca.PCAModel object at 0x7f3a2c1b9e50>",
            "<fdi_repro.detect.pca.PCAModel object at 0xADDRESS>",
        ),
        ("<Figure size 640x480 with 1 Axes>", "<Figure>"),
        ("<Figure size 533.333x400 with 8 Axes>", "<Figure>"),
        (
            "1.23 ms \u00b1 45.6 \u00b5s per loop "
            "(mean \u00b1 std. dev. of 7 runs, 1,000 loops each)",
            "TIMEIT-RESULT",
        ),
        (
            "812 ns \u00b1 3.1 ns per loop (mean \u00b1 std. dev. of 7 runs, 1000000 loops each)",
            "TIMEIT-RESULT",
        ),
        ("CPU times: user 1.2 s, sys: 31 ms, total: 1.23 s", "CPU times: TIMING"),
        ("Wall time: 2.5 s", "Wall time: TIMING"),
        ("simulated 20 runs, elapsed 3.21 s", "simulated 20 runs, elapsed TIMING"),
        ("Elapsed: 0.8s", "elapsed TIMING"),
        ("wrote /tmp/tmpab12cd/fig2.png", "wrote TMPDIR"),
        ("'/private/var/folders/x1/abc/T/pytest-7/out'", "'TMPDIR'"),
        (r"C:\Users\me\AppData\Local\Temp\tmp1\f.png", "TMPDIR"),
        (
            "/home/ci/p/.venv/lib/python3.11/site-packages/numpy/core.py:3: RuntimeWarning",
            "SITE-PACKAGES/numpy/core.py:3: RuntimeWarning",
        ),
        (
            "/tmp2/clone/fdi_repro/detect/pca.py:40: UserWarning: ...",
            "FDI_REPRO/detect/pca.py:40: UserWarning: ...",
        ),
        ("169.01257001920283", "169.01257001"),
        ("2.293742049576409e-08", "2.29374204e-08"),
        ("angle 0.12345678901 deg", "angle 0.12345678 deg"),
    ],
)
def test_masks_what_varies(text, expected):
    assert sanitize(text) == expected


@pytest.mark.parametrize(
    "text",
    [
        "fault at 840 s, detected 30 s later, isolated in 1 s",  # results, not timings
        "detection delay 2 s; fault magnitude 0.6",
        "F = 12.97, limit = 15.56, a = 2, n = 15",
        "theta = [-2.1, 1.5, -0.38, 0.01, 0.02]",
        "Kp = 1.69, Ti = 6.42 s",
        "max |difference| = 1.5e-11, mean 0.12345678",  # eight decimals or fewer: compared whole
    ],
)
def test_leaves_results_alone(text):
    assert sanitize(text) == text
