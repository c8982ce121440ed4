"""The two-cart outputs pinned to the last printed digit.

The expected files under ``expected/`` were written by the scalar-θ
implementation before the core was generalised to θ ∈ R^p (issue 12):
``verify_bank.py`` on the three shipped two-cart files with and without a
1-sample delay (and the delayed proposal), and ``monte_carlo.py`` on the
default and the robust configuration (text and JSON rows). Only the wall time
and the machine name are left out of the comparison. ``mc_two_cart_robust.*``
were rewritten when issue 12 was merged after issue 9, which changed
config/two_cart_robust.yaml (derived n_d weight, signal (14)): they are the
outputs of the scalar-θ core with issue 9 (main at da35b49), with the same
commands. The verify_two_cart_robust_* outputs were regenerated too and came
out unchanged (issue 9 kept the subsets). The verify outputs are compared
without the line of C2's overlap certificate, which came later (issue 18).
On 2026-12-18 the verify outputs of two_cart and two_cart_robust were
rewritten once more, with the same commands: the certificate's bisection now
starts from [0, 1] instead of the worst vertex's float root (so that its radii
do not depend on the eigenvalue solver), its last bracket is 2^-14 wide instead
of about 1e-4, and 13 printed margins came out 0.0001 lower (tighter); no
other character changed. Later that day the Monte Carlo outputs were rewritten:
a convergence time's interval is now clipped at the run's length (100 s), which
changed one upper end in each file (100.2 to 100.0) and the table's footnote;
no other character or JSON value changed.
"""
import json
import pathlib
import re

import pytest
from script_loading import load_script

ROOT = pathlib.Path(__file__).resolve().parents[3]
EXPECTED = pathlib.Path(__file__).resolve().parent / "expected"


def _masked(text: str) -> str:
    return re.sub(r"seed (\d+), [0-9.]+ s wall", r"seed \1, <wall> s wall", text)


def _without_c2_certificate(text: str) -> str:
    """The report as the pinned files have it: the C2 certificate line (added after them, issue 18) taken out,
    after checking that each report has exactly one."""
    lines = text.splitlines(keepends=True)
    added = [line for line in lines if line.startswith("C2 certificate (")]
    assert len(added) == text.count("Assumption C2 ("), added
    return "".join(line for line in lines if line not in added)


@pytest.mark.parametrize("name, delay", [(c, d) for c in ("two_cart", "two_cart_robust", "paper_as_printed")
                                         for d in (0, 1)])
def test_verify_bank_output_unchanged(name, delay, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    status = load_script("verify_bank").main([f"config/{name}.yaml", "--delay", str(delay)])
    expected = (EXPECTED / f"verify_{name}_delay{delay}.txt").read_text()
    assert _without_c2_certificate(capsys.readouterr().out) == expected
    assert status == (0 if "\nPASS" in expected else 1)


def test_verify_bank_proposal_unchanged(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    load_script("verify_bank").main(["config/two_cart.yaml", "--delay", "1", "--propose"])
    out = _without_c2_certificate(capsys.readouterr().out)
    assert out == (EXPECTED / "verify_two_cart_delay1_propose.txt").read_text()


@pytest.mark.parametrize("name", ["two_cart", "two_cart_robust"])
def test_monte_carlo_tables_unchanged(name, capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "rows.json"
    assert load_script("monte_carlo").main(["--config", f"config/{name}.yaml", "--no-progress", "--json", str(out)]) == 0
    assert _masked(capsys.readouterr().out) == _masked((EXPECTED / f"mc_{name}.txt").read_text())
    got, want = json.loads(out.read_text()), json.loads((EXPECTED / f"mc_{name}.json").read_text())
    for document in (got, want):
        document.pop("wall_s"), document.pop("machine")
    assert got == want
